"""Small-array helpers of the tracker's hot path: the same values as the numpy functions
they stand for, without their Python-level dispatch, which on arrays of a few dozen
elements (one per cluster or track) costs several times the arithmetic itself (a
``np.stack`` of two 30-element arrays about 10 us, filling a preallocated array 2 us).
"""
from __future__ import annotations

import importlib

import numpy as np

try:   # numpy >= 2
    from numpy._core.umath import clip as _clip
except ImportError:   # numpy 1.x
    from numpy.core.umath import clip as _clip


def stack(arrays, axis: int = 0) -> np.ndarray:
    """``np.stack(arrays, axis)`` for arrays of one shape (``axis`` >= 0)."""
    first = np.asarray(arrays[0])
    shape = first.shape[:axis] + (len(arrays),) + first.shape[axis:]
    out = np.empty(shape, np.result_type(*arrays))
    lead = (slice(None),) * axis
    for i, a in enumerate(arrays):
        out[lead + (i,)] = a
    return out


def clip(a, lo, hi) -> np.ndarray:
    """``np.clip(a, lo, hi)`` (the same ufunc, called directly)."""
    return _clip(a, lo, hi)


def flatnonzero(mask: np.ndarray) -> np.ndarray:
    """``np.flatnonzero`` of a 1-D array."""
    return mask.nonzero()[0]


def sigma2_eye(var: np.ndarray) -> np.ndarray:
    """``np.eye(2) * var[:, None, None]``: (K, 2, 2) with ``var`` on the diagonal and
    ``0 * var`` off it."""
    out = np.empty((var.shape[0], 2, 2))
    out[:, 0, 0] = out[:, 1, 1] = var
    out[:, 0, 1] = out[:, 1, 0] = 0.0 * var
    return out


def outer_sum2(w: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``np.einsum("ke,kei,kej->kij", w, u, u)`` for two terms e (w (K, 2), u (K, 2, 2)):
    sum_e w_ke u_kei u_kej, each product (w u_i) u_j, the sum from 0 as einsum takes it."""
    wu = w[:, :, None] * u                                # (K, e, i)
    p = wu[:, :, :, None] * u[:, :, None, :]              # (K, e, i, j)
    return (0.0 + p[:, 0]) + p[:, 1]


class LazyModule:
    """A module imported at the first use of one of its attributes, each attribute then kept
    on this object (a plain lookup afterwards). The tracker's compiled kernels are reached
    through these, so that importing the tracker does not import numba."""

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attr: str):
        value = getattr(importlib.import_module(self._name), attr)
        setattr(self, attr, value)
        return value
