# clutter: dense static clutter, a seeded family (a new field of cylinders per seed).
#
# Choices (units: m, s; see docs/world.md "Generators"):
# - Cylinders of radius 0.075 m fill random cells of a 0.15 m grid over a 4.5 x 6 m
#   field (30 x 40 cells), so neighbours touch; the share of filled cells is drawn per
#   seed in 0.20-0.35 before the route is carved (no cellular-automaton smoothing: the
#   clumps come from the fill itself).
# - A passable route by construction: a seeded polyline from the start to the target
#   through 3 waypoints spread across the field; no cylinder comes within 1.5 robot
#   radii of it (a free lane at least 1.5 robot diameters wide).
# - Robot radius 0.25 m, max 0.5 m/s, start (2.25, 0) -> target (2.25, 10): 10 m apart,
#   dt 0.1 s, limit 100 s, tolerance 0.25 m. Score: success x OT / clip(AT, 4 OT, 8 OT),
#   OT = shortest path / 2 m/s (docs/world.md).
# - Sensor: 720 beams over 270 deg, 0.05-10 m.
name: clutter
description: dense cylinder clutter (0.075 m cylinders on a 0.15 m grid), route carved per seed
units: m
seed: 0
bounds: {xmin: -0.5, xmax: 5.0, ymin: -1.0, ymax: 11.0}
dt: 0.1
time_limit: 100
goal_tolerance: 0.25
robot: {start: [2.25, 0.0], radius: 0.25, max_speed: 0.5}
target: {at: [2.25, 10.0]}
generators:
  - kind: cylinder_field
    region: {xmin: 0.0, xmax: 4.5, ymin: 2.0, ymax: 8.0}
    cell: 0.15
    cylinder_radius: 0.075
    fill: [0.20, 0.35]
    bends: 3
    route_radii: 1.5
sensor: {beams: 720, fov_deg: 270, range_min: 0.05, range_max: 10.0}
