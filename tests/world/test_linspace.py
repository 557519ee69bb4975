"""shared.linspace.linspace gives np.linspace's values, bit for bit."""
from __future__ import annotations

import numpy as np

from shared.linspace import linspace

SPECIAL = [0.0, -0.0, 1.0, -1.0, 0.1, 2.5, 1e-310, 5e-324, -1e-300, 1e300, -1e300,
           1.7e308, -1.7e308]


def _same(a, b, n, endpoint):
    with np.errstate(all="ignore"):
        want, got = np.linspace(a, b, n, endpoint=endpoint), linspace(a, b, n, endpoint)
    assert got.dtype == want.dtype and got.shape == want.shape
    assert np.array_equal(got.view(np.int64), want.view(np.int64)), (a, b, n, endpoint)


def test_random_ends_and_counts():
    rng = np.random.default_rng(11)
    for _ in range(5000):
        a, b = (rng.normal() * 10.0 ** int(rng.integers(-6, 7)) for _ in range(2))
        _same(a, b, int(rng.integers(0, 40)), bool(rng.random() < 0.8))


def test_special_ends():
    for a in SPECIAL:
        for b in SPECIAL:
            for n in (0, 1, 2, 3, 9, 33):
                for endpoint in (True, False):
                    _same(a, b, n, endpoint)


def test_non_finite_ends():
    for a, b in [(np.inf, 1.0), (1.0, np.nan), (-np.inf, np.inf), (np.nan, np.nan)]:
        for n in (0, 1, 2, 5):
            with np.errstate(all="ignore"):
                want, got = np.linspace(a, b, n), linspace(a, b, n)
            assert np.array_equal(want, got, equal_nan=True)
