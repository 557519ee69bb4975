"""Compiled kernels (numba) of the route's replanning (services/planner/route.py), with the
results of the numpy / scipy code they replace, bit for bit (tests/planner/test_route_kernels.py):

- :func:`grid_dijkstra`: the distances and predecessors that ``scipy.sparse.csgraph.dijkstra``
  gives from the virtual source over the graph ``Route._plan`` built (the 8-neighbour
  edges of the free cells with their costs, the source joined to the cells near the
  target), the edges made as they are relaxed, in the CSR matrix's column order. A heap
  of (distance, node) pairs: the least distance first, ties the higher node (as scipy's
  queue of (-distance, node) pops them), stale pairs skipped, an edge relaxed when it is
  strictly shorter; the same pairs pop in the same order as in scipy, so the same
  predecessors win.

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


@njit(cache=True)
def grid_dijkstra(nx, ny, lethal, w, steps, src, wsrc):
    """(dist (n + 1,), pred (n + 1,) int32), n = nx ny, of scipy's dijkstra from the virtual
    source n over the graph of ``Route._plan``: source -> src[k] at wsrc[k]; a free cell b
    -> its free 8-neighbours a (columns ascending) at steps[d] 0.5 (w[a] + w[b]), ``steps``
    (8,) the step lengths of (di, dj) = (-1,-1), (-1,0), (-1,1), (0,-1), (0,1), (1,-1),
    (1,0), (1,1). The edges are made as they are relaxed (no graph is stored)."""
    n = nx * ny
    dist = np.full(n + 1, math.inf)
    pred = np.full(n + 1, NULL, np.int32)
    done = np.zeros(n + 1, np.bool_)
    cap = 8 * n + len(src) + 1
    hd = np.empty(cap)
    hn = np.empty(cap, np.int64)
    dist[n] = 0.0
    size = _push(hd, hn, 0, 0.0, n)
    while size:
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
    return dist, pred
