# crowd-crossing: five people crossing a 4 m circle at 1 m/s in front of the robot, who
# avoid each other but not the robot (the usual crowd-navigation protocol: the robot is
# invisible to them).
#
# Choices (units: m, s; see docs/world.md "People"):
# - Robot radius 0.3 m, max 1 m/s, from (0, -4) to (0, 4) (8 m straight), dt 0.25 s,
#   limit 25 s, tolerance 0.3 m (one robot radius).
# - Five people, body radius 0.3 m, walking at 1 m/s from a random point of the circle of
#   radius 4 m about the origin to the opposite point (each coordinate of start and goal
#   moved by up to +-0.5 m), then standing there. Starts and goals keep 0.3 m between
#   bodies and 0.6 m from the robot disc at its start and at the target. ORCA (rvo2,
#   5 s horizon) among the people; a small heading wander (5 deg).
# - The layout follows the run seed. Sensor: 720 beams over 360 deg, 0.05-10 m.
name: crowd-crossing
description: five people crossing a 4 m circle at 1 m/s, robot 0.3 m at 1 m/s
units: m
seed: 0
bounds: {xmin: -6, xmax: 6, ymin: -6, ymax: 6}
dt: 0.25
time_limit: 25
goal_tolerance: 0.3
robot: {start: [0, -4], radius: 0.3, max_speed: 1.0}
target: {at: [0, 4]}
people:
  - name: crossers
    count: 5
    radius: 0.3
    speed: 1.0
    layout: {kind: circle, centre: [0, 0], radius: 4.0, jitter: 0.5}
    at_goal: stop
    heading_noise_deg: 5
sensor: {beams: 720, fov_deg: 360, range_min: 0.05, range_max: 10.0}
