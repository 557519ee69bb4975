# The process graph of goanav: which processes make up the system, what each reads and
# writes, and their settings. `make up` / `goanav up` read this file.
#
# inputs/outputs name topics of the registry (shared/topics.py); `goanav up` checks that
# every input has a producer. `settings` are passed to the service as --set KEY=VALUE.
# The launcher adds --scenario, --seed (and --lockstep, pace for the world) to every
# service whose settings have those fields, and --router and the run id to all. The
# router listens here when the endpoint is free, else on a free loopback port (docs/runs.md).
router:
  listen: tcp/127.0.0.1:7447
processes:
  - name: world
    service: world
    inputs: [cmd]
    outputs: [clock, truth, odom, target, events]
    settings: {}
  - name: sensing
    service: sensing
    inputs: [truth]
    outputs: [scan]
    settings: {}
  - name: tracking
    service: tracking
    inputs: [scan]
    outputs: [obstacles, rings]
    settings: {}
  - name: planner
    service: planner
    inputs: [clock, odom, target, obstacles]
    outputs: [cmd, plan_debug, events]
    settings:
      planner: goa
  # Optional processes, off unless `goanav up --view` / `goanav up --record FILE` starts
  # them (docs/view.md, docs/recording.md). Viewers and recorders write no topic.
  - name: view
    service: view
    inputs: [truth, odom, scan, obstacles, plan_debug, cmd]
    outputs: []
    enabled: false
    settings: {}
  - name: record
    service: recorder
    inputs: []
    outputs: []
    enabled: false
    settings: {}
  # Optional: a ROS 2 robot (rmw_zenoh) instead of world and sensing (docs/ros2.md). Enable
  # it and disable world and sensing in a copy of this file, or run it alone with
  # `goanav run ros2 --router tcp/ROBOT:7447`.
  - name: ros2
    service: ros2
    enabled: false
    inputs: [cmd]
    outputs: [clock, odom, scan, target]
    settings: {}
