# mixed20-15: the paper's fifth scenario (Fig. 9, Table 2 row 5): 20 static and 15
# moving obstacles.
#
# Choices (units: cm, s; see docs/world.md):
# - Start (5, 8) -> target (94.53, 96.29): straight distance 125.74 cm as in Table 2
#   (paper: arrival 37 s, path 140.3 cm). Robot: radius 1.5, max 5 cm/s, dt 0.1 s,
#   tolerance 2 cm, limit 120 s.
# - 20 static obstacles placed first (circles r 1.5-3.25, rectangles 3-7 x 2-3.5; 9 cm = 3
#   robot diameters between them, 3.2 cm from the walls, 4 cm from the robot disc at the
#   start and target), so the static part always leaves a path.
# - Then 15 moving ones (circles r 1.5-3, rectangles 2.5-6 x 1.5-3.5): 7 bouncing, 4
#   patrolling (legs 10-25 cm), 4 orbiting (radius 4-10 cm, the paper's circling
#   obstacle), at 0.5-4 cm/s (0.1-0.8 x the robot's speed), 3 cm from any obstacle and
#   8 cm from the robot disc at the start and target at t = 0.
name: mixed20-15
description: 20 static and 15 moving obstacles
units: cm
seed: 1
bounds: {xmin: 0, xmax: 100, ymin: 0, ymax: 100}
dt: 0.1
time_limit: 120
goal_tolerance: 2.0
speed_fraction_min: 0.1
speed_fraction_max: 0.8
robot: {start: [5, 8], radius: 1.5, max_speed: 5.0}
target: {at: [94.53, 96.29]}
populations:
  - name: static
    count: 20
    circle_radius: [1.5, 3.25]
    rect_width: [3.0, 7.0]
    rect_height: [2.0, 3.5]
    motion: static
    separation: 9.0
    wall_clearance: 3.2
    clearance: 4.0
  - name: bouncing
    count: 7
    circle_radius: [1.5, 3.0]
    rect_width: [2.5, 6.0]
    rect_height: [1.5, 3.5]
    motion: {kind: constant_velocity, speed: random}
    separation: 3.0
    wall_clearance: 2.0
    clearance: 8.0
  - name: patrolling
    count: 4
    circle_radius: [1.5, 3.0]
    rect_width: [2.5, 6.0]
    rect_height: [1.5, 3.5]
    motion: {kind: patrol, leg_length: [10, 25], speed: random, mode: back_and_forth}
    separation: 3.0
    wall_clearance: 2.0
    clearance: 8.0
  - name: orbiting
    count: 4
    circle_radius: [1.5, 3.0]
    rect_width: [2.5, 6.0]
    rect_height: [1.5, 3.5]
    motion: {kind: orbit, radius: [4, 10], speed: random}
    separation: 3.0
    wall_clearance: 2.0
    clearance: 8.0
sensor: {beams: 360, fov_deg: 360, range_min: 0.5, range_max: 25.0, noise_std: 0.0}
