"""Obstacle tracking: laser scans in, tracked obstacles (and the paper's ring sensor) out.

``core.TrackingCore`` is the pure tracker; ``shell`` runs it as the ``tracking`` service;
``replay`` feeds recorded ROS bags; ``evaluation`` scores it against the world truth.
See docs/tracking.md.
"""
