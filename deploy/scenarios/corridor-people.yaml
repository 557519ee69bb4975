# corridor-people: a 3 m wide corridor with people walking both ways, seen as legs.
#
# Choices (units: m, s; see docs/world.md "People"):
# - The corridor is the bounds: 24 m long, 3 m wide (its walls are the bounds). Robot
#   radius 0.3 m, max 1 m/s, from (2, 1.5) to (22, 1.5): 20 m; dt 0.25 s, limit 50 s,
#   tolerance 0.3 m.
# - Eight people start anywhere in the middle 4-20 m of the corridor and walk to one end
#   (drawn at random), then to the other end and back (at_goal: cycle), at 0.8-1.3 m/s
#   each, with a 10 deg heading wander; ORCA (rvo2) among them and against the walls;
#   the robot is invisible to them. Bodies of radius 0.25 m keep them apart.
# - Each person is two legs (radius 0.045 m, 0.2 m apart side to side, 0.3 m steps): the
#   laser sees two leg-size returns 0.2-0.36 m apart moving alternately, and the robot
#   collides with the legs. The ends (0.3-1 m and 23-23.7 m) lie beyond the robot's start
#   and target.
# - Sensor: 720 beams over 270 deg, 0.05-10 m, mounted on the robot (it faces +x until a
#   planner turns the robot: goa-mpc looks into its blind sector, docs/planner-mpc.md).
name: corridor-people
description: 3 m wide corridor, eight people (two legs each) walking both ways
units: m
seed: 0
bounds: {xmin: 0, xmax: 24, ymin: 0, ymax: 3}
dt: 0.25
time_limit: 50
goal_tolerance: 0.3
robot: {start: [2, 1.5], radius: 0.3, max_speed: 1.0}
target: {at: [22, 1.5]}
people:
  - name: walkers
    count: 8
    radius: 0.25
    speed: [0.8, 1.3]
    layout:
      kind: regions
      start: {xmin: 4, xmax: 20, ymin: 0.4, ymax: 2.6}
      goals:
        - {xmin: 0.3, xmax: 1.0, ymin: 0.4, ymax: 2.6}
        - {xmin: 23.0, xmax: 23.7, ymin: 0.4, ymax: 2.6}
    at_goal: cycle
    heading_noise_deg: 10
    legs: {radius: 0.045, spacing: 0.2, step: 0.3}
sensor: {beams: 720, fov_deg: 270, range_min: 0.05, range_max: 10.0, mount: robot}
