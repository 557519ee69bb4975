"""What a scan saw (``obstacles.ScanView``), compiled (numba): the first return per bearing
bin and the test of points seen through, the bits of the numpy class
(tests/planner/test_view_kernels.py), for goa-mpc's knowledge (a view per scan, with and
without the tracks) and the route's seen cells (every cell in range, every scan).

Exactness: the bins are floor(atan2(dy, dx) / bin_w) mod n, the returns' ranges math.hypot
in the kernel (C's, as np.hypot), a track's distance Python's math.hypot (its own
rounding, as the class takes it: computed outside the kernel), minima NaN-free (the
inputs are checked finite: otherwise the numpy class does the work), the wrap of an angle
numpy's float mod (shared.npsum.fmod_np); no fastmath.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from shared.npsum import fmin, fmod_np
from shared.once import run_once

from .obstacles import ScanView

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _bin(dx, dy, bin_w, n):
    k = int(math.floor(math.atan2(dy, dx) / bin_w)) % n
    return k + n if k < 0 else k


@njit(cache=True)
def first_returns(s0, s1, E, n, bin_w):
    """(n,) the least range of the returns E (P, 2) per bin from the sensor (s0, s1)."""
    first = np.full(n, np.inf)
    for k in range(E.shape[0]):
        dx, dy = E[k, 0] - s0, E[k, 1] - s1
        b = _bin(dx, dy, bin_w, n)
        first[b] = fmin(first[b], math.hypot(dx, dy))
    return first


@njit(cache=True)
def with_discs(first_in, s0, s1, D, dists, n, bin_w):
    """A copy of ``first_in`` with the discs D (M, 3) (x, y, extent) at distances ``dists``
    (M,) from the sensor hiding what is behind them: their bins get the range of their
    near side (every bin 0 when the sensor is inside one)."""
    first = first_in.copy()
    for m in range(D.shape[0]):
        x, y, e = D[m, 0], D[m, 1], D[m, 2]
        dist = dists[m]
        if dist <= e:
            for b in range(n):
                first[b] = fmin(first[b], 0.0)
            continue
        q = e / dist
        half = math.asin(q if q < 1.0 else 1.0) + bin_w
        a = math.atan2(y - s1, x - s0)
        near = dist - e
        for kk in range(int(math.floor((a - half) / bin_w)), int(math.floor((a + half) / bin_w)) + 1):
            b = kk % n
            b = b + n if b < 0 else b
            first[b] = fmin(first[b], near)
    return first


@njit(cache=True)
def seen_through(first, s0, s1, theta, n, bin_w, half_fov, range_max, Q, rng):
    """((len(Q),), True): ScanView.seen_through: no first return closer than rng in the
    point's bin and both neighbours, and (an empty bin) inside the field of view and the
    range; (_, False) when a query is not finite."""
    m = Q.shape[0]
    out = np.empty(m, np.bool_)
    lim = half_fov - bin_w
    for r in range(m):
        if not (math.isfinite(Q[r, 0]) and math.isfinite(Q[r, 1]) and math.isfinite(rng[r])):
            return out, False                     # not finite: the numpy class answers
        dx, dy = Q[r, 0] - s0, Q[r, 1] - s1
        at = math.atan2(dy, dx)
        k = int(math.floor(at / bin_w)) % n
        k = k + n if k < 0 else k
        rel = abs(fmod_np(at - theta + math.pi, TWO_PI) - math.pi)
        in_view = rel <= lim and rng[r] <= range_max
        ok = True
        for dk in range(-1, 2):
            b = (k + dk) % n
            b = b + n if b < 0 else b
            f = first[b]
            ok = ok and ((f > rng[r]) if math.isfinite(f) else in_view)
        out[r] = ok
    return out, True


@njit(cache=True)
def cells_seen(seen, centres, nx, ny, x0, y0, cell, s0, s1, first, theta, n, bin_w, half_fov,
               range_max):
    """Route.observe: mark the cells of the grid (nx x ny cells of ``cell`` from (x0, y0),
    centres (nx ny, 2)) not yet ``seen`` within the range whose centre the scan saw through
    (at its own distance, C's hypot); True when one was marked. Only the window of cells
    around the sensor is read (a finite range)."""
    lim = half_fov - bin_w
    marked = False
    i0, i1, j0, j1 = 0, nx - 1, 0, ny - 1
    if math.isfinite(range_max):
        i0 = max(int(math.floor((s0 - range_max - x0) / cell)) - 1, 0)
        i1 = min(int(math.floor((s0 + range_max - x0) / cell)) + 1, nx - 1)
        j0 = max(int(math.floor((s1 - range_max - y0) / cell)) - 1, 0)
        j1 = min(int(math.floor((s1 + range_max - y0) / cell)) + 1, ny - 1)
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            c = i * ny + j
            if seen[c]:
                continue
            dx, dy = centres[c, 0] - s0, centres[c, 1] - s1
            d = math.hypot(dx, dy)
            if not d <= range_max:
                continue
            at = math.atan2(dy, dx)
            k = int(math.floor(at / bin_w)) % n
            k = k + n if k < 0 else k
            rel = abs(fmod_np(at - theta + math.pi, TWO_PI) - math.pi)
            in_view = rel <= lim                      # d <= range_max here
            ok = True
            for dk in range(-1, 2):
                b = (k + dk) % n
                b = b + n if b < 0 else b
                f = first[b]
                ok = ok and ((f > d) if math.isfinite(f) else in_view)
            if ok:
                seen[c] = True
                marked = True
    return marked


@njit(cache=True)
def _quantile_sorted(g, q):
    """np.quantile(g, q) (method linear) of sorted g (n >= 1,): numpy's virtual index
    (n - 1) q and its lerp (from the upper value when the fraction is >= 0.5)."""
    n = g.shape[0]
    v = (n - 1) * q
    lo = math.floor(v)
    i = int(lo)
    j = min(i + 1, n - 1)
    t = v - lo
    a, b = g[i], g[j]
    d = b - a
    return b - d * (1.0 - t) if t >= 0.5 else a + d * t


@njit(cache=True)
def bearings(E, s0, s1, theta):
    """(the largest |bearing - theta| wrapped to [-pi, pi), beam spacing) of returns E
    (P >= 1, 2) seen from (s0, s1): the knowledge's field-of-view estimate and
    ``obstacles.beam_spacing`` (the lower quartile of the positive bearing gaps over 1e-9;
    inf with fewer than 8 returns or 4 gaps)."""
    n = E.shape[0]
    a = np.empty(n)
    wide = -math.inf
    for k in range(n):
        a[k] = math.atan2(E[k, 1] - s1, E[k, 0] - s0)
        w = abs(fmod_np(a[k] - theta + math.pi, TWO_PI) - math.pi)
        if w != w:
            wide = math.nan
        elif wide == wide and w > wide:
            wide = w
    if n < 8:
        return wide, math.inf
    a = np.sort(a)
    g = np.empty(n - 1)
    m = 0
    for k in range(n - 1):
        x = a[k + 1] - a[k]
        if x > 1e-9:
            g[m] = x
            m += 1
    if m < 4:
        return wide, math.inf
    return wide, _quantile_sorted(np.sort(g[:m]), 0.25)


@njit(cache=True)
def blind_near(P, sx, sy, theta, f0, width, range_max):
    """(n,) bool: points P (n, 2) outside the field of view [f0, f0 + width] about heading
    theta of a sensor at (sx, sy) and within its range (SeenMap.update's numpy test)."""
    out = np.empty(P.shape[0], np.bool_)
    for k in range(P.shape[0]):
        dx, dy = P[k, 0] - sx, P[k, 1] - sy
        a = math.atan2(dy, dx) - theta - f0
        out[k] = fmod_np(a, TWO_PI) > width and math.hypot(dx, dy) <= range_max
    return out


def _finite(*xs) -> bool:
    """Every number of the arrays and floats xs finite."""
    return all(math.isfinite(x) if isinstance(x, float) else bool(np.isfinite(x).all()) for x in xs)


def compiles(view: ScanView) -> bool:
    """True when the kernels give ``view``'s answers for any finite query (its sensor,
    heading, field of view and range finite, its bins float64)."""
    ok = getattr(view, "_compiles", None)
    if ok is None:
        ok = (len(view.s) == 2 and _finite(float(view.s[0]), float(view.s[1]), float(view.theta),
                                         float(view.half_fov), float(view.range_max))
              and view.first.dtype == np.float64 and view.first.flags.c_contiguous)
    return ok


class CompiledScanView(ScanView):
    """``obstacles.ScanView`` with its bins and its test compiled (the same attributes and
    answers); :meth:`hiding` adds the tracks to a view of the returns alone."""

    def __init__(self, sensor, theta, returns, discs, bin_w, half_fov, range_max):
        E = np.ascontiguousarray(returns, float).reshape(-1, 2)
        D = np.ascontiguousarray(discs, float).reshape(-1, 3)
        s = np.asarray(sensor, float)
        self._args = (sensor, theta, E, bin_w, half_fov, range_max)
        if not _finite(E, D, s, float(theta), float(bin_w)):
            super().__init__(sensor, theta, returns, discs, bin_w, half_fov, range_max)
            self._compiles = None
            return
        self.s, self.theta = s, float(theta)
        self.n = max(int(math.ceil(2.0 * math.pi / max(bin_w, 1e-6))), 8)
        self.bin_w = 2.0 * math.pi / self.n
        self.half_fov, self.range_max = float(half_fov), float(range_max)
        first = first_returns(float(s[0]), float(s[1]), E, self.n, self.bin_w)
        self.first = self._hide(first, D) if len(D) else first
        self._compiles = None
        self._compiles = compiles(self)

    def _hide(self, first: np.ndarray, D: np.ndarray) -> np.ndarray:
        s0, s1 = self.s[0], self.s[1]
        # Python's math.hypot (its own rounding, not C's) as the numpy class takes it
        dists = np.array([math.hypot(x - s0, y - s1) for x, y in D[:, :2].tolist()], float)
        return with_discs(first, float(s0), float(s1), D, dists, self.n, self.bin_w)

    def hiding(self, discs) -> "ScanView":
        """This view with the discs (M, 3) (x, y, extent) hiding what is behind them (as
        if they had been given with the returns)."""
        D = np.ascontiguousarray(discs, float).reshape(-1, 3)
        sensor, theta, E, bin_w, half_fov, range_max = self._args
        if not (_finite(D, E, self.s, self.theta, float(bin_w))):      # the numpy class's way
            return CompiledScanView(sensor, theta, E, D, bin_w, half_fov, range_max)
        out = object.__new__(CompiledScanView)
        out.__dict__.update(self.__dict__)
        out.first = self._hide(self.first, D) if len(D) else self.first.copy()
        return out

    def seen_through(self, Q: np.ndarray, rng: np.ndarray) -> np.ndarray:
        Q = np.ascontiguousarray(Q, float).reshape(-1, 2)
        rng = np.ascontiguousarray(np.broadcast_to(np.asarray(rng, float), (len(Q),)))
        if self._compiles:
            out, ok = seen_through(self.first, float(self.s[0]), float(self.s[1]), self.theta,
                                   self.n, self.bin_w, self.half_fov, self.range_max, Q, rng)
            if ok:
                return out
        return super().seen_through(Q, rng)


@run_once
def warm() -> None:
    """Load the kernels (compiled if the cache is empty) with the types a cycle uses: once
    per process, so that no cycle pays for it."""
    E = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.5]])
    v = CompiledScanView(np.zeros(2), 0.0, E, np.zeros((0, 3)), 0.1, 2.0, 5.0)
    v = v.hiding(np.array([[2.0, 2.0, 0.5]]))
    v.seen_through(E, np.ones(3))
    cells_seen(np.zeros(3, np.bool_), E, 3, 1, -1.5, 0.0, 1.0, 0.0, 0.0, v.first, v.theta, v.n,
               v.bin_w, v.half_fov, v.range_max)
    bearings(np.ones((9, 2)) * np.arange(9.0)[:, None], 0.0, 0.0, 0.0)
    warm_blind()


@run_once
def warm_blind() -> None:
    """Load :func:`blind_near` (SeenMap's, also the command guard's) once per process."""
    blind_near(np.zeros((1, 2)), 0.0, 0.0, 0.0, -1.0, 2.0, 5.0)
