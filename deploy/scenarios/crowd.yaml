# crowd: the crowd-crossing family, five to ten people per seed.
#
# Choices (units: m, s; see docs/world.md "People"): as crowd-crossing.yaml (robot 0.3 m
# at 1 m/s from (0, -4) to (0, 4), dt 0.25 s, limit 25 s; people of radius 0.3 m at
# 1 m/s from a point of the 4 m circle to the opposite point, +-0.5 m of noise, ORCA among
# them, invisible robot), but the number of people is drawn per seed in 5-10, with their
# angles; starts and goals keep 0.3 m between bodies and 0.6 m from the robot disc at its
# start and at the target.
name: crowd
description: five to ten people crossing a 4 m circle at 1 m/s (count and angles per seed)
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
    count: [5, 10]
    radius: 0.3
    speed: 1.0
    layout: {kind: circle, centre: [0, 0], radius: 4.0, jitter: 0.5}
    at_goal: stop
    heading_noise_deg: 5
sensor: {beams: 720, fov_deg: 360, range_min: 0.05, range_max: 10.0}
