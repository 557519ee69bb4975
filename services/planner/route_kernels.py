"""Compiled kernels (numba) of the route's replanning (services/planner/route.py), with the
results of the numpy / scipy code they replace, bit for bit (tests/planner/test_route_kernels.py):

- :func:`grid_settle` (from :func:`grid_start`; :func:`grid_dijkstra` all at once): the
  distances and predecessors that ``scipy.sparse.csgraph.dijkstra`` gives from the
  virtual source over the graph ``Route._plan`` built (the 8-neighbour edges of the free
  cells with their costs, the source joined to the cells near the target), the edges
  made as they are relaxed, in the CSR matrix's column order; the search can stop at a
  distance and go on later (the nodes within it are final: the route settles only what
  its queries need, see Route.settle). A heap
  of (distance, node) pairs: the least distance first, ties the higher node (as scipy's
  queue of (-distance, node) pops them), stale pairs skipped, an edge relaxed when it is
  strictly shorter; the same pairs pop in the same order as in scipy, so the same
  predecessors win.
- :func:`taut`: the greedy line of sight that pulls the route's cells taut.

Exactness: the edge cost is the numpy expression (step length x 0.5 x (w_a + w_b)) and a
distance is the sum along the path in the same order (dist[u] + w); no fastmath.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

NULL = -9999          # scipy's NULL_IDX: no predecessor


@njit(cache=True)
def _less(d1, n1, d2, n2):
    return d1 < d2 or (d1 == d2 and n1 > n2)


@njit(cache=True)
def _push(hd, hn, size, d, v):
    """Push (d, v) onto the heap of ``size`` pairs; the new size."""
    k = size
    while k > 0:
        p = (k - 1) // 2
        if _less(d, v, hd[p], hn[p]):
            hd[k], hn[k] = hd[p], hn[p]
            k = p
        else:
            break
    hd[k], hn[k] = d, v
    return size + 1


@njit(cache=True)
def _pop(hd, hn, size):
    """Remove the least pair (read hd[0], hn[0] first); the new size."""
    size -= 1
    if size:
        ld, ln = hd[size], hn[size]
        k = 0
        while True:
            c = 2 * k + 1
            if c >= size:
                break
            if c + 1 < size and _less(hd[c + 1], hn[c + 1], hd[c], hn[c]):
                c += 1
            if _less(hd[c], hn[c], ld, ln):
                hd[k], hn[k] = hd[c], hn[c]
                k = c
            else:
                break
        hd[k], hn[k] = ld, ln
    return size


def grid_start(n: int, n_src: int):
    """A search from the virtual source n: (dist, pred, done, heap keys, heap nodes), the
    source's pair on the heap (size 1)."""
    dist = np.full(n + 1, math.inf)
    pred = np.full(n + 1, NULL, np.int32)
    done = np.zeros(n + 1, np.bool_)
    hd = np.empty(8 * n + n_src + 1)
    hn = np.empty(8 * n + n_src + 1, np.int64)
    dist[n], hd[0], hn[0] = 0.0, 0.0, n
    return dist, pred, done, hd, hn


@njit(cache=True)
def grid_settle(nx, ny, lethal, w, steps, src, wsrc, dist, pred, done, hd, hn, size, bound,
                most=-1):
    """Go on with the search of :func:`grid_start` while the least pair is within
    ``bound``: then every node of distance <= bound is final (its dist and pred), every
    other's dist above bound (``most`` >= 0: stop after that many pairs too). Returns the
    heap's new size (0: all final).

    The graph of ``Route._plan``: source -> src[k] at wsrc[k]; a free cell b -> its free
    8-neighbours a (columns ascending) at steps[d] 0.5 (w[a] + w[b]), ``steps`` (8,) the
    step lengths of (di, dj) = (-1,-1), (-1,0), (-1,1), (0,-1), (0,1), (1,-1), (1,0), (1,1);
    the edges are made as they are relaxed (no graph is stored)."""
    n = nx * ny
    while size and hd[0] <= bound and most != 0:
        most -= 1
        d, v = hd[0], hn[0]
        size = _pop(hd, hn, size)
        if done[v]:
            continue
        done[v] = True
        if v == n:
            for k in range(len(src)):
                u = src[k]
                nd = d + wsrc[k]
                if not done[u] and nd < dist[u]:
                    dist[u], pred[u] = nd, v
                    size = _push(hd, hn, size, nd, u)
            continue
        i, j = v // ny, v % ny
        wv = w[v]
        s = 0
        for di in range(-1, 2):
            for dj in range(-1, 2):
                if di == 0 and dj == 0:
                    continue
                ia, ja = i + di, j + dj
                if 0 <= ia < nx and 0 <= ja < ny:
                    u = ia * ny + ja
                    if not lethal[u] and not done[u]:
                        nd = d + steps[s] * 0.5 * (w[u] + wv)
                        if nd < dist[u]:
                            dist[u], pred[u] = nd, v
                            size = _push(hd, hn, size, nd, u)
                s += 1
    return size


@njit(cache=True)
def settle_rows(nx, ny, lethal, w, steps, src, wsrc, dist, pred, done, hd, hn, size, ks, d):
    """Go on with the search until each row r of min_c dist[ks[r, c]] + d[r, c] is below
    the least pair on the heap (then that minimum is final: a cell not final reads at least
    that pair), checked every 64 pairs. Returns the heap's new size."""
    while size:
        top = hd[0]
        ok = True
        for r in range(ks.shape[0]):
            m = math.inf
            for c in range(ks.shape[1]):
                x = dist[ks[r, c]] + d[r, c]
                if x < m:
                    m = x
            if not m < top:
                ok = False
                break
        if ok:
            break
        size = grid_settle(nx, ny, lethal, w, steps, src, wsrc, dist, pred, done, hd, hn, size,
                           math.inf, 64)
    return size


def grid_dijkstra(nx, ny, lethal, w, steps, src, wsrc):
    """(dist (n + 1,), pred (n + 1,) int32), n = nx ny, of the whole search (scipy's)."""
    dist, pred, done, hd, hn = grid_start(nx * ny, len(src))
    grid_settle(nx, ny, lethal, w, steps, src, wsrc, dist, pred, done, hd, hn, 1, math.inf)
    return dist, pred


@njit(cache=True)
def taut(P, lethal, x0, y0, cell, nx, ny):
    """Indices of the vertices of polyline P (n, 2) kept by ``Route._trace``'s greedy line
    of sight: from vertex i, the last one before the first that a segment from i cannot
    see (it crosses a lethal cell: samples linspace(0, 1, M)[1:-1] of every segment, M
    from the farthest of the rest, every half cell, at most 400), or the last vertex."""
    n = P.shape[0]
    out = np.empty(n, np.int64)
    out[0] = 0
    m = 1
    i = 0
    half = 0.5 * cell
    while i < n - 1:
        ax, ay = P[i, 0], P[i, 1]
        L = 0.0
        for b in range(i + 1, n):
            h = math.hypot(P[b, 0] - ax, P[b, 1] - ay)
            if h > L:
                L = h
        M = int(min(max(2, math.ceil(L / half)), 400))
        step = 1.0 / (M - 1)
        bad = -1
        for b in range(i + 1, n):
            bx, by = P[b, 0] - ax, P[b, 1] - ay
            for s in range(1, M - 1):
                f = s * step + 0.0
                ii = min(max(int(math.floor((ax + f * bx - x0) / cell)), 0), nx - 1)
                jj = min(max(int(math.floor((ay + f * by - y0) / cell)), 0), ny - 1)
                if lethal[ii * ny + jj]:
                    bad = b - (i + 1)
                    break
            if bad >= 0:
                break
        i = i + 1 + (max(bad - 1, 0) if bad >= 0 else max(n - i - 2, 0))
        out[m] = i
        m += 1
    return out[:m]


@njit(cache=True)
def edt(free):
    """``scipy.ndimage.distance_transform_edt(free)`` of a 2-D bool grid (nx, ny) with at
    least one cell not free, in cells: the distance of every cell to the nearest cell not
    free (0 there). Rows first (the distance along j), then the lower envelope of
    parabolas along i (Felzenszwalb and Huttenlocher) on those squared distances; all
    squared distances are integers, exact in floats, so the result is sqrt of the least
    one, as scipy's (whose nearest cell may differ among equals; its distance cannot)."""
    nx, ny = free.shape
    g = np.empty((nx, ny))
    for i in range(nx):
        last = -1
        for j in range(ny):
            if not free[i, j]:
                last = j
            g[i, j] = float(j - last) if last >= 0 else math.inf
        last = -1
        for j in range(ny - 1, -1, -1):
            if not free[i, j]:
                last = j
            if last >= 0 and last - j < g[i, j]:
                g[i, j] = float(last - j)
    out = np.empty((nx, ny))
    v = np.empty(nx, np.int64)
    z = np.empty(nx + 1)
    f = np.empty(nx)
    for j in range(ny):
        k = -1
        for q in range(nx):
            f[q] = g[q, j] * g[q, j]
            if f[q] == math.inf:
                continue
            if k < 0:
                k = 0
                v[0], z[0], z[1] = q, -math.inf, math.inf
                continue
            s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
            while s <= z[k]:
                k -= 1
                s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
            k += 1
            v[k], z[k], z[k + 1] = q, s, math.inf
        if k < 0:
            for q in range(nx):
                out[q, j] = math.inf
            continue
        k = 0
        for q in range(nx):
            while z[k + 1] < q:
                k += 1
            d = q - v[k]
            out[q, j] = math.sqrt(float(d * d) + f[v[k]])
    return out


@njit(cache=True)
def cells_near(centres, nx, ny, x0, y0, cell, px, py, r):
    """(flat indices ascending, distances) of the cells whose centre (centres (nx ny, 2))
    lies within r of (px, py): ``np.flatnonzero(np.hypot(*(centres - p).T) <= r)`` and
    those hypots (C's, as numpy's), read only in the window of cells around p (finite
    p and r)."""
    i0 = max(int(math.floor((px - r - x0) / cell)) - 1, 0)
    i1 = min(int(math.floor((px + r - x0) / cell)) + 1, nx - 1)
    j0 = max(int(math.floor((py - r - y0) / cell)) - 1, 0)
    j1 = min(int(math.floor((py + r - y0) / cell)) + 1, ny - 1)
    m = max(i1 - i0 + 1, 0) * max(j1 - j0 + 1, 0)
    idx = np.empty(m, np.int64)
    d = np.empty(m)
    c = 0
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            k = i * ny + j
            h = math.hypot(centres[k, 0] - px, centres[k, 1] - py)
            if h <= r:
                idx[c], d[c] = k, h
                c += 1
    return idx[:c], d[:c]


@njit(cache=True)
def around(Q, w, x0, y0, cell, nx, ny):
    """Route._around: the cells (N, (2w+1)^2) of the (2w+1)^2 block around each point of Q
    (N, 2) (indices clipped into the grid, rows of the block in i then j order) and the
    distances sqrt(dx dx + dy dy) from the point to their centres."""
    N, m = Q.shape[0], 2 * w + 1
    ks = np.empty((N, m * m), np.int64)
    d = np.empty((N, m * m))
    for r in range(N):
        i = int(math.floor((Q[r, 0] - x0) / cell))
        j = int(math.floor((Q[r, 1] - y0) / cell))
        c = 0
        for a in range(-w, w + 1):
            I = min(max(i + a, 0), nx - 1)
            dx = Q[r, 0] - (x0 + (I + 0.5) * cell)
            for b in range(-w, w + 1):
                J = min(max(j + b, 0), ny - 1)
                dy = Q[r, 1] - (y0 + (J + 0.5) * cell)
                ks[r, c] = I * ny + J
                d[r, c] = math.sqrt(dx * dx + dy * dy)
                c += 1
    return ks, d
