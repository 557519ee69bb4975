# tiny: a short episode for the evaluation tests (a few seconds of sim time): one square
# between the start and the target, one slow mover, 5 cm/s robot.
name: tiny
description: one static square between start and target, one mover (evaluation tests)
units: cm
seed: 1
bounds: {xmin: 0, xmax: 30, ymin: 0, ymax: 20}
dt: 0.1
time_limit: 20
goal_tolerance: 1.0
robot: {start: [3, 10], radius: 1.0, max_speed: 5.0}
target: {at: [25, 10]}
obstacles:
  - {name: square, shape: rect, width: 4.0, height: 4.0, at: [14, 10]}
  - name: mover
    shape: circle
    radius: 1.0
    at: [20, 4]
    motion: {kind: constant_velocity, speed: random, heading_deg: random}
sensor: {beams: 90, fov_deg: 360, range_min: 0.2, range_max: 10.0, noise_std: 0.01}
