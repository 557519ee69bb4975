"""Sensing service: the simulated 2D laser (world truth in, LaserScan out).

``core``: pure ray casting and the scan model; ``shell``: settings, the node and ``main``.
"""
