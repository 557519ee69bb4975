"""The laser's ray casting against rotated boxes, compiled (numba): the nearest box hit
of every beam in one pass, bit for bit ``ray_box_distances(...).min(axis=0)`` (the numpy
form stays in services/sensing/core.py: the reference of tests/sensing/test_raycast_kernel.py).

Imported on the first scan with boxes (``import services.sensing.core`` loads no numba).
The circles (:func:`nearest_circle_hits`): their ``b = f @ dirs.T`` is a BLAS product,
whose kernel rounds each element as one fused multiply-add onto a rounded product,
fma(f1, d1, f0 d0) (OpenBLAS's dgemm here; a matrix of one row or one column goes another
way); whether this process's BLAS does is checked once on random scenes
(:func:`circles_match_numpy`), and where it does not the circles stay numpy.

Exactness: each elementwise expression is numpy's in the same order (no fastmath; numpy's
error model: 1 / 0 is inf), ``np.minimum`` / ``np.maximum`` as numpy defines them (the
first operand when equal, NaN propagated), the minimum over boxes in numpy's order of an
axis-0 reduction (box 0, then 1, ...).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from shared.libm import fma as _fma
from shared.npsum import fmax as _max, fmin as _min


@njit(cache=True, error_model="numpy")
def nearest_circle_hits(origin, dirs, centres, radii):
    """Per beam (B,), ``ray_circle_distances(origin, dirs, centres, radii).min(axis=0)``
    over C >= 1 circles (C, B >= 2: BLAS's matrix product), the same expressions."""
    B, C = dirs.shape[0], centres.shape[0]
    out = np.empty(B)
    for k in range(C):
        fx = origin[0] - centres[k, 0]                  # f = o - c
        fy = origin[1] - centres[k, 1]
        c = (fx * fx + fy * fy) - radii[k] * radii[k]   # |f|^2 - r^2
        for j in range(B):
            if c <= 0.0:                                # origin inside / on the circle
                t = 0.0
            else:
                b = _fma(fy, dirs[j, 1], fx * dirs[j, 0])   # d . f as the BLAS kernel
                disc = b * b - c
                t_near = -b - np.sqrt(disc if disc >= 0.0 or disc != disc else 0.0)
                t = t_near if (disc >= 0.0 and t_near >= 0.0) else np.inf
            out[j] = t if k == 0 else _min(out[j], t)
    return out


@njit(cache=True, error_model="numpy")
def nearest_box_hits(origin, dirs, centres, half, cos, sin):
    """Per beam (B,), the least of ``ray_box_distances(origin, dirs, centres, half,
    theta)`` over the K >= 1 boxes (cos / sin of theta given)."""
    B, K = dirs.shape[0], centres.shape[0]
    out = np.empty(B)
    for k in range(K):
        c, s = cos[k], sin[k]
        rx = origin[0] - centres[k, 0]
        ry = origin[1] - centres[k, 1]
        ox = c * rx + s * ry                            # o' = R(-theta) (o - c)
        oy = -s * rx + c * ry
        hx, hy = half[k, 0], half[k, 1]
        inside = abs(ox) <= hx and abs(oy) <= hy
        for b in range(B):
            ux, uy = dirs[b, 0], dirs[b, 1]
            if inside:
                t = 0.0
            else:
                ix = 1.0 / (c * ux + s * uy)            # d' = R(-theta) d, slabs
                iy = 1.0 / (-s * ux + c * uy)
                x1, x2 = (-hx - ox) * ix, (hx - ox) * ix
                y1, y2 = (-hy - oy) * iy, (hy - oy) * iy
                t_enter = _max(_min(x1, x2), _min(y1, y2))
                t_exit = _min(_max(x1, x2), _max(y1, y2))
                t = t_enter if (t_enter <= t_exit and t_enter >= 0.0) else np.inf
            out[b] = t if k == 0 else _min(out[b], t)
    return out


def scene(rng: np.random.Generator, n_circles: int, beams: int, scale: float = 1.0):
    """A random scene for the circles' check: an origin, beam directions (cos, sin of a
    turned fan), circles around it (some containing it, some touching a beam)."""
    o = rng.uniform(-50.0, 50.0, 2) * scale
    a = rng.uniform(-np.pi, np.pi) + np.arange(beams) * (2.0 * np.pi / beams)
    dirs = np.stack([np.cos(a), np.sin(a)], axis=1)
    c = o + rng.uniform(-30.0, 30.0, (n_circles, 2)) * scale
    r = rng.uniform(0.2, 8.0, n_circles) * scale
    return o, dirs, c, r


def circles_match_numpy(reference, n: int = 24) -> bool:
    """Whether :func:`nearest_circle_hits` equals ``reference(...).min(axis=0)`` (numpy's
    ``ray_circle_distances``), signs of zeros included, on ``n`` random scenes (about
    30 000 beam-circle pairs: 20 ms)."""
    rng = np.random.default_rng(12345)
    for i in range(n):
        o, d, c, r = scene(rng, 2 + (7 * i) % 17, (2, 3, 90, 360)[i % 4],
                           (1.0, 100.0, 0.01)[i % 3])
        want = reference(o, d, c, r).min(axis=0)
        got = nearest_circle_hits(o, d, c, r)
        if not (np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))):
            return False
    return True
