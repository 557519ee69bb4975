# static30: the paper's first scenario (Fig. 5, Table 2 row 1): 30 static obstacles,
# circles and rectangles mixed, scattered at random between the start and the target.
#
# Choices (units: cm, s; see docs/world.md):
# - 100 x 100 cm area; start (10, 8) -> target (96.12, 94.12): straight distance 121.79 cm
#   as in Table 2. The paper reports arrival 40.15 s and a 149.79 cm path: a robot of
#   5 cm/s top speed gets there in 25-40 s, the 120 s limit leaves room for detours.
# - Robot disc radius 1.5 cm, holonomic, max 5 cm/s, dt 0.1 s (0.5 cm per step at full
#   speed, a third of the radius), goal reached within 2 cm.
# - Obstacles a few cm (circles r 1.5-3.25, rectangles 3-7 x 2-3.5 at any angle), placed
#   by seeded rejection sampling with a 9 cm gap between obstacles (3 robot diameters:
#   every corridor is at least that wide), 3.2 cm from the walls (more than a robot
#   diameter, so no obstacle seals a pocket) and 4 cm from the robot disc at the start
#   and at the target. With disjoint inflated obstacles away from the walls a
#   collision-free path always exists. The layout follows the run seed.
# - Sensor: 360 beams over 360 deg, 25 cm range, no noise (the paper's range sensor).
name: static30
description: 30 static obstacles (circles and rectangles) between start and target
units: cm
seed: 1
bounds: {xmin: 0, xmax: 100, ymin: 0, ymax: 100}
dt: 0.1
time_limit: 120
goal_tolerance: 2.0
robot: {start: [10, 8], radius: 1.5, max_speed: 5.0}
target: {at: [96.12, 94.12]}
populations:
  - name: static
    count: 30
    shapes: {circle: 0.5, rect: 0.5}
    circle_radius: [1.5, 3.25]
    rect_width: [3.0, 7.0]
    rect_height: [2.0, 3.5]
    rect_theta_deg: [0, 180]
    motion: static
    separation: 9.0
    wall_clearance: 3.2
    clearance: 4.0
sensor: {beams: 360, fov_deg: 360, range_min: 0.5, range_max: 25.0, noise_std: 0.0}
