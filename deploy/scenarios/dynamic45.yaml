# dynamic45: the paper's second scenario (Fig. 6, Table 2 row 2): 45 moving obstacles,
# circles and rectangles, moving slower than the robot.
#
# Choices (units: cm, s; see docs/world.md):
# - 100 x 100 cm area; start (8, 10) -> target (96.35, 95.32): straight distance 122.82 cm
#   as in Table 2 (paper: arrival about 38 s, path 135.33 cm). Robot as in static30:
#   radius 1.5, max 5 cm/s, dt 0.1 s, tolerance 2 cm, limit 120 s.
# - Obstacles smaller than in static30 (circles r 1.5-3, rectangles 2.5-6 x 1.5-3.5) since
#   there are 45 of them. The paper says "arbitrary paths" and shows straight movers and
#   circling ones: 25 constant-velocity movers bouncing off the walls, 10 patrolling back
#   and forth between random waypoints (legs 10-30 cm), 10 on orbits of radius 4-10 cm.
# - Speeds drawn uniformly in [0.1, 0.8] x the robot's 5 cm/s (0.5-4 cm/s): always slower
#   than the robot, the paper's assumption.
# - Placement at t = 0: 3 cm (one robot diameter) between obstacles, 2 cm from the walls,
#   8 cm from the robot disc at the start and at the target, so that nothing is on the
#   robot when the episode starts. Moving obstacles pass through each other.
name: dynamic45
description: 45 moving obstacles (bouncing, patrolling, orbiting), slower than the robot
units: cm
seed: 1
bounds: {xmin: 0, xmax: 100, ymin: 0, ymax: 100}
dt: 0.1
time_limit: 120
goal_tolerance: 2.0
speed_fraction_min: 0.1
speed_fraction_max: 0.8
robot: {start: [8, 10], radius: 1.5, max_speed: 5.0}
target: {at: [96.35, 95.32]}
populations:
  - name: bouncing
    count: 25
    circle_radius: [1.5, 3.0]
    rect_width: [2.5, 6.0]
    rect_height: [1.5, 3.5]
    motion: {kind: constant_velocity, speed: random, heading_deg: random}
    separation: 3.0
    wall_clearance: 2.0
    clearance: 8.0
  - name: patrolling
    count: 10
    circle_radius: [1.5, 3.0]
    rect_width: [2.5, 6.0]
    rect_height: [1.5, 3.5]
    motion: {kind: patrol, waypoints: 2, leg_length: [10, 30], speed: random, mode: back_and_forth}
    separation: 3.0
    wall_clearance: 2.0
    clearance: 8.0
  - name: orbiting
    count: 10
    circle_radius: [1.5, 3.0]
    rect_width: [2.5, 6.0]
    rect_height: [1.5, 3.5]
    motion: {kind: orbit, radius: [4, 10], speed: random, direction: random}
    separation: 3.0
    wall_clearance: 2.0
    clearance: 8.0
sensor: {beams: 360, fov_deg: 360, range_min: 0.5, range_max: 25.0, noise_std: 0.0}
