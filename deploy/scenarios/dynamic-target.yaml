# dynamic-target: the paper's third scenario (Fig. 7, Table 2 row 3): a moving target
# and no obstacles.
#
# Choices (units: cm, s; see docs/world.md):
# - Start (10, 15); the target starts at (85, 73.52): straight distance 95.13 cm as in
#   Table 2. The paper's robot travelled only 80.93 cm in 20.1 s: the target came towards
#   it. Here the target replays a recorded trajectory ([t, x, y], linearly interpolated,
#   last point held): it drifts towards the robot's side at 1.1-1.4 cm/s for 40 s, then
#   stops. A robot pursuing it at its full 5 cm/s catches it after about 15 s with a
#   75 cm path (the paper's GOA: 20.1 s, 80.93 cm).
# - Robot as in the other scenarios: radius 1.5, max 5 cm/s, dt 0.1 s, tolerance 2 cm,
#   limit 120 s. No obstacles; the sensor is kept for the rest of the pipeline.
name: dynamic-target
description: a moving target (recorded trajectory), no obstacles
units: cm
seed: 1
bounds: {xmin: 0, xmax: 100, ymin: 0, ymax: 100}
dt: 0.1
time_limit: 120
goal_tolerance: 2.0
robot: {start: [10, 15], radius: 1.5, max_speed: 5.0}
target:
  motion:
    kind: trajectory
    points:
      - [0.0, 85.0, 73.52]
      - [10.0, 78.0, 62.0]
      - [20.0, 66.0, 55.0]
      - [30.0, 55.0, 53.0]
      - [40.0, 48.0, 45.0]
sensor: {beams: 360, fov_deg: 360, range_min: 0.5, range_max: 25.0, noise_std: 0.0}
