# static30-unicycle: static30 (see static30.yaml) with a differential-drive robot: forward
# speed and turn rate (max_omega 3.33 rad/s = max_speed / radius), starting at heading 0
# (+x), 45 degrees off the target's bearing. Planners are followed by the tracking
# controller (docs/ros2.md).
name: static30-unicycle
description: static30 with a differential-drive (unicycle) robot
units: cm
seed: 1
bounds: {xmin: 0, xmax: 100, ymin: 0, ymax: 100}
dt: 0.1
time_limit: 120
goal_tolerance: 2.0
robot: {start: [10, 8], radius: 1.5, max_speed: 5.0, drive: unicycle, start_heading_deg: 0}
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
