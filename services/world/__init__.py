"""World simulation service: scenario in, ground truth, odometry, target and clock out;
velocity commands in, episode outcome (with metrics) out.

``core.py`` is the pure simulation (:class:`WorldCore`), ``motion.py`` the vectorised
motion models, ``shell.py`` the Zenoh service (realtime and lockstep clocks), ``cli.py``
the ``goanav scenario check|show`` commands. See docs/world.md.
"""
