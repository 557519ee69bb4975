"""The inlined exp and hypot (shared/libm.py) against libm's, bit for bit: the
main range at random magnitudes, GOA's arguments densely, the range's ends, the special
values (libm's own call there) and libm's answer when told not to be fast."""
from __future__ import annotations

import math

import numpy as np
import pytest

from shared import libm as ek


def _libm(a: np.ndarray) -> np.ndarray:
    return np.array([math.exp(x) if not math.isnan(x) else x for x in a.tolist()]) \
        if a.size < 2000 else ek._libm_into(a, np.empty_like(a))


def test_this_machines_libm_is_matched():
    assert ek.matches_libm()


@pytest.mark.parametrize("seed", range(3))
def test_exp_is_libms_bits(seed):
    a = ek.sample(1_000_000, seed=100 + seed)
    got = ek.exp_into(a, np.empty_like(a), a.size, True)
    np.testing.assert_array_equal(got.view(np.uint64), _libm(a).view(np.uint64))


def test_specials_and_partial_lengths():
    a = np.array([np.nan, np.inf, -np.inf, 0.0, -0.0, 1e-320, 2.0 ** -55, 709.7, 710.0,
                  -745.2, -746.0, 512.0, -512.0, 1.0, -1.0])
    with np.errstate(all="ignore"):
        want = ek._libm_into(a, np.empty_like(a))
        for fast in (True, False):
            got = ek.exp_into(a, np.full_like(a, 7.0), a.size, fast)
            np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64))
    out = np.full(5, 7.0)
    ek.exp_into(np.ones(5), out, 3, True)                 # only the first n are written
    assert out[3] == 7.0 and out[0] == math.exp(1.0)


@pytest.mark.parametrize("seed", range(2))
def test_hypot_is_libms_bits(seed):
    """Over the whole range, its thresholds, like sizes, tiny ratios, zeros, inf and NaN:
    np.hypot (libm's) and the inlined one, bit for bit."""
    x, y = ek.hypot_sample(1_000_000, seed=200 + seed)
    with np.errstate(all="ignore"):
        got, want = ek._hypots(x, y, True), np.hypot(x, y)
        assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
        assert np.array_equal(ek._hypots(x, y, False).view(np.uint64), want.view(np.uint64))
