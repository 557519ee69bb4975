"""The numpy formulation of GOA's update (services/planner/goa.py before it was compiled):
the reference the kernel (services/planner/kernels.py ``goa_update``) must equal bit for
bit (tests/planner/test_kernels.py)."""
from __future__ import annotations

import functools

import numpy as np

from services.planner.goa import EPS, F_ATTR, L_ATTR, normalise_distances, social_force


@functools.lru_cache(maxsize=8)
def _triangle(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of the (N, N) entries i <= j, and for every entry (i, j) of the
    matrix the position of (min(i, j), max(i, j)) among them (the mirror map)."""
    i, j = np.triu_indices(n)
    upper = i * n + j
    full = np.empty(n * n, np.intp)
    full[upper] = full[j * n + i] = np.arange(len(upper))
    return upper, full


def _symmetric_force(r: np.ndarray, f: float, l: float) -> np.ndarray:
    """s(r) of eq. (3) for a symmetric (N, N) r: the exponentials (the dear part) on the
    upper triangle only, mirrored (element by element the same values as on all of r)."""
    n = r.shape[0]
    upper, full = _triangle(n)
    return social_force(r.reshape(-1)[upper], f, l)[full].reshape(n, n)


def _weights(dx: np.ndarray, dy: np.ndarray, normalise: str, f: float,
             l: float) -> np.ndarray:
    """s(d^_ij) / (d_ij + eps) (N, N) of one pair of coordinates, d_ij = |x_j - x_i|:
    symmetric, so computed on the upper triangle (i <= j) and mirrored, element by element
    the same values as on the whole matrix (``minmax`` needs the whole: it is)."""
    if normalise == "minmax":
        d = np.sqrt(dx * dx + dy * dy)
        return _symmetric_force(normalise_distances(d[None], normalise)[0], f, l) / (d + EPS)
    n = dx.shape[0]
    upper, full = _triangle(n)
    x, y = dx.reshape(-1)[upper], dy.reshape(-1)[upper]
    d = np.sqrt(x * x + y * y)                                      # d_ij, i <= j
    if normalise == "max":                                          # one block: scalars
        dmax = float(d.max())
        r = 1.0 + d * (3.0 / dmax if dmax > 0.0 else 0.0)           # 1 + 3 d / max d
    else:
        r = normalise_distances(d[None, None], normalise)[0, 0]
    w = social_force(r, f, l) / (d + EPS)
    return w[full].reshape(n, n)                                    # mirrored


def goa_update(X: np.ndarray, T: np.ndarray, c: float, lb: np.ndarray, ub: np.ndarray, *,
               distance: str = "full", normalise: str = "max",
               f_attr: float = F_ATTR, l_attr: float = L_ATTR) -> np.ndarray:
    """One synchronous GOA position update, eq. (7), then clamping to [lb, ub] (numpy)."""
    X = np.asarray(X, float)
    n, dim = X.shape
    b = 2 if distance == "pairs" else dim           # block size: a pair, or all of D
    if dim % b:
        raise ValueError("pairs distance needs an even dimension count (pad it)")
    if b == 2:   # pairs: one pair at a time, one (N_i, N_j) array per coordinate
        S = np.empty((n, dim))
        for k in range(0, dim, 2):                                  # loop over pairs, not agents
            x, y = X[:, k], X[:, k + 1]
            dx = x[None, :] - x[:, None]                            # x_j - x_i: (N_i, N_j)
            dy = y[None, :] - y[:, None]
            w = _weights(dx, dy, normalise, f_attr, l_attr)         # s(d^_ij) / (d_ij + eps)
            S[:, k] = (w * dx).sum(axis=1)                          # sum_j s(d^) (x_j - x_i)/(d+eps)
            S[:, k + 1] = (w * dy).sum(axis=1)
    else:        # one D-dimensional distance: agent-first, (N_i, N_j, D)
        diff = X[None, :, :] - X[:, None, :]                        # x_j - x_i
        d2 = np.einsum("ijk,ijk->ij", diff, diff)                   # d_ij^2: (N, N)
        if normalise == "minmax":                                   # needs the whole matrix
            d = np.sqrt(d2)[None]                                   # d_ij: (1, N, N)
            s = _symmetric_force(normalise_distances(d, normalise)[0], f_attr, l_attr)
            w = s / (d[0] + EPS)                                    # s / (d_ij + eps)
        else:                                                       # d symmetric: i <= j only
            upper, full = _triangle(n)
            d = np.sqrt(d2.reshape(-1)[upper])                      # d_ij, i <= j
            s = social_force(normalise_distances(d[None, None], normalise)[0, 0], f_attr, l_attr)
            w = (s / (d + EPS))[full].reshape(n, n)                 # s(d^_ij) / (d_ij + eps)
        S = np.einsum("ij,ijk->ik", w, diff)                        # sum_j s(d^) (x_j - x_i)/(d+eps)
    half = (np.asarray(ub, float) - np.asarray(lb, float)) / 2.0   # (ub_d - lb_d) / 2
    X_new = c * (c * half[None, :] * S) + np.asarray(T, float)[None, :]   # (7)
    return np.clip(X_new, lb, ub)
