# doors: walls across the way with one door each, a seeded family; a thick wall makes its
# door a corridor.
#
# Choices (units: m, s; see docs/world.md "Generators"):
# - An 8 x 12 m room; robot radius 0.25 m, max 0.5 m/s, from (4, 0.8) to (4, 11.2)
#   (10.4 m), dt 0.1 s, limit 100 s, tolerance 0.25 m.
# - Two or three walls per seed, evenly spread over 15-85 % of the straight line, wall to
#   wall across the room, each 0.1-1.2 m thick (a door up to a 1.2 m long corridor), with
#   a door 1.5 robot widths (0.75 m) wide at a uniform lateral position, at least a robot
#   diameter from the side walls. Consecutive walls are at least 1 m apart.
# - Sensor: 720 beams over 270 deg, 0.05-10 m.
name: doors
description: two or three walls with a 1.5 robot widths door each (thin or corridor-deep)
units: m
seed: 0
bounds: {xmin: 0, xmax: 8, ymin: 0, ymax: 12}
dt: 0.1
time_limit: 100
goal_tolerance: 0.25
robot: {start: [4, 0.8], radius: 0.25, max_speed: 0.5}
target: {at: [4, 11.2]}
generators:
  - kind: walls
    count: [2, 3]
    door_robot_widths: 1.5
    thickness: [0.1, 1.2]
    span: [0.15, 0.85]
sensor: {beams: 720, fov_deg: 270, range_min: 0.05, range_max: 10.0}
