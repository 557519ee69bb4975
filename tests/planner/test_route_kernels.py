"""The route's compiled Dijkstra (services/planner/route_kernels.py) against scipy's over the
graph that the numpy code builds (the reference: the 8-neighbour edge lists of the free
cells, their costs, a virtual source joined to cells near the target, csr_matrix):
distances and predecessors bit for bit, on grids with many equal costs (ties) and with
random ones, cells of cm and m sizes, a line of cells, and the Route's own grids."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from services.planner import route_kernels as rk
from services.planner.baselines._grid import Grid
from services.planner.route import NEIGHBOURS, Route, RouteConfig
from shared import messages as m


def _edges(grid: Grid):
    """All directed 8-neighbour edges (a, b, length) of the grid (the numpy reference)."""
    i, j = np.meshgrid(np.arange(grid.nx), np.arange(grid.ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    A, B, W = [], [], []
    for di, dj in [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]:
        ok = (i + di >= 0) & (i + di < grid.nx) & (j + dj >= 0) & (j + dj < grid.ny)
        A.append((i * grid.ny + j)[ok])
        B.append(((i + di) * grid.ny + j + dj)[ok])
        W.append(np.full(int(ok.sum()), grid.cell * math.hypot(di, dj)))
    return np.concatenate(A), np.concatenate(B), np.concatenate(W)


def scipy_route(grid: Grid, lethal, w, src, wsrc):
    """(dist, pred) of scipy's dijkstra from the virtual source over the numpy-built graph."""
    A0, B0, W0 = _edges(grid)
    n = grid.size
    ok = ~lethal[A0] & ~lethal[B0]
    A, B = A0[ok], B0[ok]
    W = W0[ok] * 0.5 * (w[A] + w[B])
    rows = np.concatenate([np.full(len(src), n), B])
    cols = np.concatenate([src, A])
    vals = np.concatenate([wsrc, W])
    G = csr_matrix((vals, (rows, cols)), shape=(n + 1, n + 1))
    return dijkstra(G, directed=True, indices=n, return_predecessors=True)


def compiled_route(grid: Grid, lethal, w, src, wsrc):
    steps = np.array([grid.cell * math.hypot(di, dj) for di, dj in NEIGHBOURS])
    return rk.grid_dijkstra(grid.nx, grid.ny, lethal, w, steps, src.astype(np.int64), wsrc)


@pytest.mark.parametrize("seed", range(40))
def test_grid_dijkstra_has_scipys_distances_and_predecessors(seed):
    rng = np.random.default_rng(seed)
    nx, ny = (int(v) for v in rng.integers(1, 45, 2))
    if seed == 0:
        nx = 1                                                       # a line of cells
    cell = float(rng.choice([0.5, 0.075, 1.0 / 3, 2.0]))            # cm and m cells
    g = Grid(0.0, 0.0, cell, nx, ny)
    lethal = rng.uniform(size=g.size) < [0.0, 0.15, 0.4][seed % 3]
    w = np.ones(g.size) if seed % 2 else 1.0 + 4.0 * rng.uniform(size=g.size) ** 2
    src = np.flatnonzero(~lethal & (rng.uniform(size=g.size) < 0.05))
    wsrc = np.full(len(src), cell) if seed % 4 == 1 else np.maximum(rng.uniform(size=len(src)) * cell, 1e-12)
    d0, p0 = scipy_route(g, lethal, w, src, wsrc)
    d1, p1 = compiled_route(g, lethal, w, src, wsrc)
    assert np.array_equal(d0, d1)
    assert np.array_equal(p0, p1)
    if len(src) and seed % 2:
        assert (p1[np.isfinite(d1)] != rk.NULL).sum() > 1            # ties were resolved


def test_route_plans_as_scipy_on_its_own_grid():
    """A route round a wall: its ctg and predecessors are scipy's on the same field."""
    rt = Route(RouteConfig(radius=1.0, cell=0.5, spread=2.0, world_margin=10.0))
    ys = np.arange(-6.0, 6.0, 0.25)
    wall = np.stack([np.full_like(ys, 5.0), ys], 1)
    p, goal = np.array([0.0, 0.0]), np.array([10.0, 0.0])
    rt.update(0.0, p, goal, None, wall, None)
    rt.settle(math.inf)
    g = rt.grid
    lethal, w = rt._field(rt.obst)
    lethal = rt.lethal                                               # as planned (near p freed)
    dg = np.hypot(*(rt.centres - rt.goal[None]).T)
    src = np.flatnonzero((dg <= 1.5 * g.cell) & ~lethal)
    d0, p0 = scipy_route(g, lethal, w, src, np.maximum(dg[src], 1e-12))
    assert np.array_equal(rt.ctg, d0[:g.size]) and np.array_equal(rt.pred, p0[:g.size])
    assert math.isfinite(rt.value(p[None])[0]) and rt.value(p[None])[0] > 10.0   # round the wall


def numpy_taut(P, lethal, g: Grid) -> np.ndarray:
    """The numpy greedy line of sight of ``Route._trace`` (the reference): the vertices kept."""
    def visible(a, B):
        L = float(np.hypot(*(B - a[None]).T).max()) if len(B) else 0.0
        M = int(min(max(2, math.ceil(L / (0.5 * g.cell))), 400))
        f = np.linspace(0.0, 1.0, M)[1:-1]
        S = a[None, None] + f[None, :, None] * (B - a[None])[:, None]
        i = np.clip(np.floor((S[..., 0] - g.x0) / g.cell).astype(int), 0, g.nx - 1)
        j = np.clip(np.floor((S[..., 1] - g.y0) / g.cell).astype(int), 0, g.ny - 1)
        return ~lethal[i * g.ny + j].any(axis=1)
    out, i = [0], 0
    while i < len(P) - 1:
        vis = visible(P[i], P[i + 1:])
        bad = np.flatnonzero(~vis)
        i = i + 1 + max(int(bad[0]) - 1 if len(bad) else len(vis) - 1, 0)
        out.append(i)
    return np.array(out)


@pytest.mark.parametrize("seed", range(30))
def test_taut_keeps_the_vertices_of_numpy(seed):
    """Random walks over random grids (cells of cm and m), some crossing lethal cells."""
    rng = np.random.default_rng(seed)
    nx, ny = (int(v) for v in rng.integers(2, 60, 2))
    cell = float(rng.choice([0.5, 0.075, 1.0 / 3, 2.0]))
    g = Grid(float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5)), cell, nx, ny)
    lethal = rng.uniform(size=g.size) < [0.0, 0.05, 0.2][seed % 3]
    steps = rng.choice([-1, 0, 1], (int(rng.integers(1, 120)), 2))
    ij = np.clip(np.cumsum(steps, 0) + [nx // 2, ny // 2], 0, [nx - 1, ny - 1])
    P = np.vstack([[g.x0 + rng.uniform(0, nx * cell), g.y0 + rng.uniform(0, ny * cell)],
                   g.centres_of(ij[:, 0] * ny + ij[:, 1]), [g.x0 + 0.3 * cell, g.y0 + 0.6 * cell]])
    keep = rk.taut(P, lethal, g.x0, g.y0, g.cell, g.nx, g.ny)
    ref = numpy_taut(P, lethal, g)
    assert np.array_equal(keep, ref)
    assert keep[0] == 0 and keep[-1] == len(P) - 1


def test_lazy_route_gives_the_values_of_the_whole_search():
    """Values, best cells and routes asked of a route settled only as far as needed are
    those of the same route searched to the end."""
    rng = np.random.default_rng(2)
    pts = rng.uniform(0.0, 30.0, (300, 2))
    B = m.Bounds(xmin=0.0, xmax=30.0, ymin=0.0, ymax=30.0)
    goal = np.array([28.0, 15.0])
    lazy, full = (Route(RouteConfig(radius=0.5, cell=0.25, spread=1.0, unknown=1.0)) for _ in range(2))
    for k, p in enumerate(([2.0, 15.0], [20.0, 10.0], [27.0, 15.5])):
        p = np.asarray(p)
        for rt in (lazy, full):
            rt.reset()
            rt.update(0.0, p, goal, B, pts, None)
        full.settle(math.inf)
        assert lazy.top < math.inf
        Q = rng.uniform(0.0, 30.0, (200, 2))
        near = p + rng.normal(0.0, 1.0, (50, 2))
        for q in (near, Q):                                          # near first, then all over
            assert np.array_equal(lazy.value(q), full.value(q))
        assert lazy.reachable(p) == full.reachable(p)
        assert np.array_equal(lazy.path, full.path) and len(lazy.path) >= 2
        lazy.settle(math.inf)
        assert np.array_equal(lazy.ctg, full.ctg) and np.array_equal(lazy.pred, full.pred)


def test_edt_is_scipys():
    """The compiled distance transform against scipy's on random grids: sparse and dense
    obstacles, one obstacle cell, a line of cells, a single row or column."""
    from scipy.ndimage import distance_transform_edt

    rng = np.random.default_rng(5)
    for _ in range(150):
        nx, ny = (int(x) for x in rng.integers(1, 120, 2))
        obst = rng.random((nx, ny)) < rng.choice([0.002, 0.02, 0.2, 0.7])
        if not obst.any():
            obst[rng.integers(nx), rng.integers(ny)] = True
        assert np.array_equal(rk.edt(~obst), distance_transform_edt(~obst))
    for shape in ((1, 50), (50, 1), (1, 1)):
        obst = np.zeros(shape, bool)
        obst.flat[0] = True
        assert np.array_equal(rk.edt(~obst), distance_transform_edt(~obst))


def test_cells_near_are_numpys():
    """The cells within a distance of a point, read in a window (Route._near): the same
    indices and hypots as numpy over every cell, in m and cm grids, near and past the edges."""
    rng = np.random.default_rng(8)
    for scale in (1.0, 100.0):
        g = Grid(-3.0 * scale, -2.0 * scale, 0.15 * scale, 60, 41)
        C = g.centres()
        for _ in range(60):
            q = rng.uniform(-5, 8, 2) * scale
            r = float(rng.choice([0.1, 0.3, 1.0, 20.0])) * scale
            k, d = rk.cells_near(C, g.nx, g.ny, g.x0, g.y0, g.cell, float(q[0]), float(q[1]), r)
            h = np.hypot(*(C - q[None]).T)
            ref = np.flatnonzero(h <= r)
            assert np.array_equal(k, ref) and np.array_equal(d, h[ref])


def test_cells_around_are_numpys():
    """Route._around compiled against its numpy version: blocks of 3 x 3 and 5 x 5 cells
    around points inside and outside the grid (clipped), in m and cm."""
    rng = np.random.default_rng(12)
    for scale in (1.0, 100.0):
        rt = Route(RouteConfig(radius=0.25 * scale, cell=0.125 * scale, spread=0.5 * scale))
        rt.update(0.0, np.zeros(2), np.array([4.0, 1.0]) * scale,
                  m.Bounds(xmin=-5 * scale, xmax=5 * scale, ymin=-3 * scale, ymax=3 * scale),
                  np.zeros((0, 2)), None)
        Q = rng.uniform(-7, 7, (200, 2)) * scale
        for w in (1, 2, 3):
            ks, d = rt._around(Q, w)
            ks0, d0 = rt._around_numpy(Q, w)
            assert np.array_equal(ks, ks0) and np.array_equal(d, d0)
