"""The Python glue of a tracking step as it was before it was compiled, kept as the
reference of the kernels that replaced it (``tests/tracking/test_glue_kernels.py``)."""
from __future__ import annotations

import numpy as np

from services.tracking.freespace import FreeSpace, in_free_space
from services.tracking.segmentation import Detections, ScanView


def evidence(fs: FreeSpace, dets: Detections, view: ScanView
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``FreeSpace.evidence`` before ``freespace_kernel.free_or`` / ``left_ids`` /
    ``free_points``: a free-space test per lag and direction, numpy between them."""
    xy = dets.xy
    fwd = np.zeros(xy.shape[0], bool)
    ids = []
    for old in fs._earlier():
        if xy.shape[0]:
            fwd |= in_free_space(old.view, xy, fs.k, fs.noise_frac, fs.noise_abs)
        if old.ids.size:
            v = in_free_space(view, old.xy, fs.k, fs.noise_frac, fs.noise_abs)
            hit = np.bincount(old.inv[v], minlength=old.ids.size)
            ids.append(old.ids[hit >= old.need])
    sig = fs.noise_frac * np.hypot(*(xy[fwd] - view.origin).T) + fs.noise_abs
    left = np.unique(np.concatenate(ids)) if ids else np.zeros(0, np.int64)
    return xy[fwd], fs.k * sig, left
