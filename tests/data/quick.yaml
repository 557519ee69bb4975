# quick: a static episode of about 6 s sim time for the system tests that run in realtime
# (process faults, the planner host's cut): short.yaml's robot, sensor and obstacle shapes
# on two fifths of its area, 4 obstacles; seed 1 passes one of them close by (a detour of
# some 3 cm off the straight line).
name: quick
description: 4 static obstacles between start and target, about 6 s (realtime system tests)
units: cm
seed: 1
bounds: {xmin: 0, xmax: 32, ymin: 0, ymax: 32}
dt: 0.1
time_limit: 60
goal_tolerance: 2.0
robot: {start: [5, 5], radius: 1.5, max_speed: 5.0}
target: {at: [27, 27]}
populations:
  - name: static
    count: 4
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
