# dead-ends: a U-shaped dead end across the straight line, opening towards the robot, a
# seeded family.
#
# Choices (units: m, s; see docs/world.md "Generators"):
# - A 10 x 12 m room; robot radius 0.25 m, max 0.5 m/s, from (5, 1) to (5, 11) (10 m),
#   dt 0.1 s, limit 100 s, tolerance 0.25 m.
# - The U's back wall at 55-65 % of the straight line, inner width 1.5-3 m, arms 1.5-3 m
#   long, walls 0.15 m thick, its axis up to 1 m to either side of the line: a robot
#   that drives straight at the target enters the U and must come out again. The way
#   around it is at least 2.3 m wide on the nearer side.
# - Sensor: 720 beams over 270 deg, 0.05-10 m.
name: dead-ends
description: a U-shaped dead end across the straight line (size and place per seed)
units: m
seed: 0
bounds: {xmin: 0, xmax: 10, ymin: 0, ymax: 12}
dt: 0.1
time_limit: 100
goal_tolerance: 0.25
robot: {start: [5, 1], radius: 0.25, max_speed: 0.5}
target: {at: [5, 11]}
generators:
  - kind: u_trap
    at: [0.55, 0.65]
    offset: [-1.0, 1.0]
    inner_width: [1.5, 3.0]
    depth: [1.5, 3.0]
    thickness: 0.15
sensor: {beams: 720, fov_deg: 270, range_min: 0.05, range_max: 10.0}
