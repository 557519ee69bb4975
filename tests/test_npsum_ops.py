"""shared.npsum's float minimum, maximum and mod give numpy's bits (np.minimum, np.maximum,
np.mod), infinities and NaN included; signed zeros too, but for min / max of 0.0 and -0.0,
where they keep the first (numpy's array loop the second)."""
from __future__ import annotations

import numpy as np

from shared.npsum import fmax, fmin, fmod_np
from shared.seeding import stream_rng

SPECIAL = [0.0, -0.0, 1.0, -1.0, 2.5, -2.5, np.inf, -np.inf, np.nan]


def pairs():
    rng = stream_rng(1, "test.npsum_ops")
    a = np.concatenate([rng.normal(0.0, 10.0, 500), np.repeat(SPECIAL, len(SPECIAL))])
    b = np.concatenate([rng.normal(0.0, 3.0, 500), np.tile(SPECIAL, len(SPECIAL))])
    return a, b


def same_bits(x: np.ndarray, y: np.ndarray) -> bool:
    return bool(np.array_equal(x.view(np.int64), y.view(np.int64)) or
                (np.array_equal(np.isnan(x), np.isnan(y)) and
                 np.array_equal(x[~np.isnan(x)].view(np.int64), y[~np.isnan(y)].view(np.int64))))


def test_min_max_mod_are_numpys():
    a, b = pairs()
    with np.errstate(all="ignore"):
        for ours, theirs in ((fmin, np.minimum), (fmax, np.maximum), (fmod_np, np.mod)):
            got = np.array([ours(x, y) for x, y in zip(a, b)])
            tie = (a == b) & (a == 0.0) & (ours is not fmod_np)   # 0.0 against -0.0
            assert same_bits(got[~tie], theirs(a, b)[~tie]), ours.__name__
            assert same_bits(got[tie], a[tie]), ours.__name__  # the first of a zero tie
