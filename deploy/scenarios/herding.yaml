# herding: movers sweeping towards the corner the robot starts in, a seeded family.
#
# Choices (units: m, s; see docs/world.md "People"):
# - A 10 x 10 m room; robot radius 0.3 m, max 1 m/s, from (1.5, 1.5) near the corner to
#   (8.5, 8.5) (9.9 m), dt 0.1 s, limit 40 s, tolerance 0.3 m.
# - Four to eight movers per seed (bodies of radius 0.3 m) start in the 3-9.5 m square,
#   away from the target, and walk at 0.5-0.8 m/s to goals in the robot's corner
#   (0.4-3 m square), where they stop: a front that pushes a retreating robot into the
#   corner. ORCA (rvo2) among them and against the walls; the robot is invisible to them.
#   Starts keep 0.6 m between bodies (room to slip through early).
# - Sensor: 720 beams over 360 deg, 0.05-10 m.
name: herding
description: four to eight movers sweeping towards the robot's corner
units: m
seed: 0
bounds: {xmin: 0, xmax: 10, ymin: 0, ymax: 10}
dt: 0.1
time_limit: 40
goal_tolerance: 0.3
robot: {start: [1.5, 1.5], radius: 0.3, max_speed: 1.0}
target: {at: [8.5, 8.5]}
people:
  - name: herd
    count: [4, 8]
    radius: 0.3
    speed: [0.5, 0.8]
    separation: 0.6
    layout:
      kind: regions
      start: {xmin: 3, xmax: 9.5, ymin: 3, ymax: 9.5}
      goals: [{xmin: 0.4, xmax: 3.0, ymin: 0.4, ymax: 3.0}]
    at_goal: stop
    heading_noise_deg: 5
sensor: {beams: 720, fov_deg: 360, range_min: 0.05, range_max: 10.0}
