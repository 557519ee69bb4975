# short: an ordinary static episode of about 12 s sim time for the tests that run the
# whole system (process faults, several hosts, start order, `goanav up`): static30's
# robot, sensor and obstacle shapes on a quarter of its area, 8 obstacles.
name: short
description: 8 static obstacles between start and target, about 12 s (system tests)
units: cm
seed: 1
bounds: {xmin: 0, xmax: 50, ymin: 0, ymax: 50}
dt: 0.1
time_limit: 60
goal_tolerance: 2.0
robot: {start: [5, 5], radius: 1.5, max_speed: 5.0}
target: {at: [45, 45]}
populations:
  - name: static
    count: 8
    shapes: {circle: 0.5, rect: 0.5}
    circle_radius: [1.5, 3.25]
    rect_width: [3.0, 7.0]
    rect_height: [2.0, 3.5]
    rect_theta_deg: [0, 180]
    motion: static
    separation: 7.0
    wall_clearance: 3.2
    clearance: 4.0
sensor: {beams: 360, fov_deg: 360, range_min: 0.5, range_max: 25.0, noise_std: 0.0}
