"""ROS 2 bridge: a ROS 2 robot running rmw_zenoh (or behind zenoh-bridge-ros2dds) as
goanav's base and laser. ``core.py``: CDR <-> goanav conversions (pure); ``shell.py``: the
Zenoh service. See docs/ros2.md."""
