"""Load the tracker's compiled kernels (numba, ``*_kernel.py``) once per process, before
its first real scan: a tracker that met a kernel only at the scan that first needs it paid
its loading there (tens of ms at a first confirmation or a first merge, 0.66 s at the first
scan). :func:`warm_kernels` steps a private tracker through a short synthetic scene, in
metres and in cm, that reaches every stage: circles that stand, move, and touch one
another, a row of touching circles (a wall), and a pair of legs walking; then one mover
alone. Called when the first ``TrackingCore`` of a process is made, as the planners load
theirs; compiled once per install by ``goanav warm`` (numba's cache).

Then the objects alive at that point (the imported modules, numba's and pydantic's
structures: some 170 000 of them) are moved out of the cyclic garbage collector's reach
(``gc.freeze``, once per process, after one ``gc.collect``): a full collection had to
traverse them all, 35-70 ms, and one came every 100-300 scans of a tracker, inside a step
(the tracking step's longest). Objects made later are collected as before.
"""
from __future__ import annotations

import gc
import math

import numpy as np

from shared.once import run_once

BEAMS = 360
RANGE_MAX = 8.0   # m
DT = 0.1          # s
SCANS = 40


def ray_circle_ranges(origin: np.ndarray, angles: np.ndarray, centres: np.ndarray,
                      radii: np.ndarray, range_max: float) -> np.ndarray:
    """Range (B,) of the nearest circle along each beam from ``origin``, +inf: none within
    ``range_max``. |o + t d - c| = r: t = -b - sqrt(b^2 - q), b = d.(o - c), q = |o - c|^2 - r^2."""
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)            # (B, 2)
    oc = origin[None, :] - centres                                     # (C, 2)
    b = d @ oc.T                                                       # (B, C)
    q = np.einsum("ij,ij->i", oc, oc) - radii ** 2                     # (C,)
    disc = b * b - q[None, :]
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    t[(disc < 0.0) | (t <= 0.0)] = np.inf
    r = t.min(axis=1) if centres.size else np.full(angles.size, np.inf)
    r[r > range_max] = np.inf
    return r


def _scene(k: int, alone: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """The circles (centres (C, 2) m, radii (C,) m) at scan k; ``alone``: the mover alone
    (a table of one track: numpy calls its field views contiguous, another kernel type)."""
    t = k * DT
    if alone:
        return np.array([[1.0, -2.0 + 1.0 * t]]), np.array([0.2])
    circles = [((2.0, 0.0), 0.3),                                      # stands
               ((1.0, -2.0 + 1.0 * t), 0.2),                            # passes at 1 m/s
               ((-2.0, 1.0), 0.2),                                      # stands ...
               ((-2.0, -1.0 + 0.45 * t), 0.2)]                          # ... until this one touches it
    circles += [((x, 3.0), 0.075) for x in np.arange(-1.5, 1.6, 0.15)]   # a wall of touching cylinders
    step = 0.3 * math.sin(math.pi * t / 0.6)                            # a walker's legs, 1 m/s
    for side, phase in ((-0.1, 1.0), (0.1, -1.0)):
        circles.append(((3.0 - 1.0 * t + phase * 0.5 * step, -2.5 + side), 0.045))
    c = np.array([xy for xy, _ in circles], float)
    r = np.array([rr for _, rr in circles], float)
    return c, r


def synthetic_scans(unit: str, scans: int = SCANS, alone: bool = False) -> list:
    """LaserScan messages of the synthetic scene in ``unit`` ("m" or "cm"), a still laser at
    the origin looking all round (``alone``: one mover only)."""
    from shared.messages import LaserScan, Pose2D
    from shared.units import metres_per

    s = 1.0 / metres_per(unit)                       # length unit per metre
    inc = 2.0 * math.pi / BEAMS
    angles = -math.pi + inc * np.arange(BEAMS)
    out = []
    for k in range(scans):
        c, r = _scene(k, alone)
        ranges = ray_circle_ranges(np.zeros(2), angles, c * s, r * s, RANGE_MAX * s)
        out.append(LaserScan(stamp=k * DT, seq=k, angle_min=float(angles[0]),
                             angle_max=float(angles[-1]), angle_increment=inc,
                             range_min=0.01 * s, range_max=RANGE_MAX * s,
                             ranges=[float(v) for v in ranges], pose=Pose2D(x=0.0, y=0.0),
                             unit=unit))
    return out


@run_once
def warm_kernels() -> None:
    """Step a private tracker through the synthetic scene in m and in cm (once per process)."""
    from .core import TrackingCore
    from .filters import warm

    for unit, alone in (("m", False), ("cm", False), ("m", True)):
        core = TrackingCore()
        for scan in synthetic_scans(unit, alone=alone):
            core.step(scan)
    warm()
    warm_rows()
    freeze_heap()


def warm_rows() -> None:
    """The per-row kernels of the glue on a table of one row and of two (numpy calls the
    field views of a one-row table contiguous: another kernel type), where the scenes may
    not reach them: a lone track missed, a lone track given a ring verdict."""
    from .segmentation import ScanView
    from .tracker import MultiTracker
    from .settings import TrackingParams
    from .tracks import track_dtype
    from .arrays import LazyModule

    tk = LazyModule(f"{__package__}.track_kernel")
    p = TrackingParams().resolved("m", None)[0].track_params()
    for T in (1, 2):
        mt = MultiTracker(p)
        mt.tab = np.zeros(T, track_dtype(mt.M))
        x_pred, ext = np.zeros((T, 2)), np.ones(T)
        view = ScanView(np.zeros(2), 0.0, 0.1, np.full(63, np.inf), 8.0, True)
        mt._missed(np.zeros(1, np.intp), x_pred, ext, view)
        tab = mt.tab
        tk.ring_rows(tab["last_detection"], np.zeros(1, np.int64), np.zeros(1, bool),
                     tab["ring_verdict"], tab["ring_approaching"], tab["ring_st"],
                     tab["ring_mv"], tab["ring_moving"], 1, 1)


def freeze_heap() -> None:
    """Collect once, then leave every object alive now to the permanent generation
    (``gc.freeze``): later full collections traverse only what was made afterwards."""
    gc.collect()
    gc.freeze()
