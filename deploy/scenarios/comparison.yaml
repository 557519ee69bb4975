# comparison: the environment of the paper's planner comparison (Fig. 10, Table 3): 10
# static and 5 moving obstacles, start-target distance exactly 122.96 cm.
#
# Choices (units: cm, s; see docs/world.md):
# - Start (8, 5) -> target (92.8, 94.04): (84.8, 89.04) = 4.24 x (20, 21), a 20-21-29
#   right triangle, so the straight distance is exactly 4.24 x 29 = 122.96 cm.
#   (Paper: GOA path 144.34 cm in 32.02 s.) Robot: radius 1.5, max 5 cm/s, dt 0.1 s,
#   tolerance 2 cm, limit 120 s.
# - A fixed, hand-placed layout (no random placement, the same for every seed), so that
#   planners are compared on one environment as in the paper. The 10 static obstacles
#   (circles and rectangles) sit on and beside the straight line; every gap between two
#   of them is at least 9 cm (3 robot diameters), and at least 3.5 cm to the walls, so a
#   collision-free path exists. tests/world checks it.
# - The 5 moving obstacles (the paper's arrows): three straight movers bouncing off the
#   walls, one small orbit in the gap between s5 and s6 and one patrol across the far end, at
#   1.5-2.5 cm/s: slower than the robot's 5 cm/s.
name: comparison
description: Table 3 environment, 10 static + 5 moving obstacles, fixed layout
units: cm
seed: 1
bounds: {xmin: 0, xmax: 100, ymin: 0, ymax: 100}
dt: 0.1
time_limit: 120
goal_tolerance: 2.0
robot: {start: [8, 5], radius: 1.5, max_speed: 5.0}
target: {at: [92.8, 94.04]}
obstacles:
  # static, in order along the straight line
  - {name: s1, shape: circle, radius: 3.0, at: [20.05, 18.38]}
  - {name: s2, shape: rect, width: 8.0, height: 3.0, theta_deg: 30, at: [36.0, 23.0]}
  - {name: s3, shape: circle, radius: 2.5, at: [24.5, 36.0]}
  - {name: s4, shape: rect, width: 6.0, height: 4.0, theta_deg: -40, at: [41.11, 39.76]}
  - {name: s5, shape: circle, radius: 3.5, at: [44.0, 56.5]}
  - {name: s6, shape: circle, radius: 2.0, at: [58.5, 45.0]}
  - {name: s7, shape: rect, width: 7.0, height: 2.5, theta_deg: 80, at: [61.08, 62.17]}
  - {name: s8, shape: circle, radius: 3.0, at: [76.5, 67.0]}
  - {name: s9, shape: rect, width: 5.0, height: 3.0, theta_deg: 15, at: [68.0, 80.5]}
  - {name: s10, shape: circle, radius: 2.5, at: [84.5, 83.5]}
  # moving
  - name: m1
    shape: circle
    radius: 2.0
    at: [22.0, 62.0]
    motion: {kind: constant_velocity, vx: 1.5, vy: -1.5}
  - name: m2
    shape: rect
    width: 5.0
    height: 2.5
    at: [80.0, 30.0]
    motion: {kind: constant_velocity, vx: -2.0, vy: 1.0}
  - name: m3
    shape: circle
    radius: 2.0
    motion: {kind: orbit, centre: [51.5, 50.5], radius: 3.5, speed: 1.5, phase_deg: 135}
  - name: m4
    shape: rect
    width: 4.0
    height: 2.0
    theta_deg: 45
    motion: {kind: patrol, waypoints: [[62.0, 94.0], [94.0, 66.0]], speed: 2.0, mode: back_and_forth}
  - name: m5
    shape: circle
    radius: 1.8
    at: [12.0, 45.0]
    motion: {kind: constant_velocity, vx: 2.4, vy: -0.6}
sensor: {beams: 360, fov_deg: 360, range_min: 0.5, range_max: 25.0, noise_std: 0.0}
