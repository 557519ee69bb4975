# dynamic-target-static30: the paper's fourth scenario (Fig. 8, Table 2 row 4): a moving
# target among 30 static obstacles.
#
# Choices (units: cm, s; see docs/world.md):
# - Start (10, 8); the target starts at (95.5, 95.01): straight distance 121.99 cm as in
#   Table 2 (paper: arrival 33.8-40.8 s, path 126.53 cm). It patrols back and forth at
#   1 cm/s towards the middle of the top edge and down again (legs of 35 and 25 cm), so
#   the robot has to follow it.
# - 30 static obstacles as in static30 (circles r 1.5-3.25, rectangles 3-7 x 2-3.5, 9 cm =
#   3 robot diameters between obstacles, 3.2 cm from the walls, 4 cm from the robot disc
#   at the start). The random placement also keeps 4 cm from the robot disc anywhere on
#   the target's path, so the target never enters an obstacle.
# - Robot as elsewhere: radius 1.5, max 5 cm/s, dt 0.1 s, tolerance 2 cm, limit 120 s.
name: dynamic-target-static30
description: a patrolling target among 30 static obstacles
units: cm
seed: 1
bounds: {xmin: 0, xmax: 100, ymin: 0, ymax: 100}
dt: 0.1
time_limit: 120
goal_tolerance: 2.0
robot: {start: [10, 8], radius: 1.5, max_speed: 5.0}
target:
  motion:
    kind: patrol
    waypoints: [[95.5, 95.01], [62.0, 85.0], [55.0, 60.0]]
    speed: 1.0
    mode: back_and_forth
populations:
  - name: static
    count: 30
    circle_radius: [1.5, 3.25]
    rect_width: [3.0, 7.0]
    rect_height: [2.0, 3.5]
    motion: static
    separation: 9.0
    wall_clearance: 3.2
    clearance: 4.0
sensor: {beams: 360, fov_deg: 360, range_min: 0.5, range_max: 25.0, noise_std: 0.0}
