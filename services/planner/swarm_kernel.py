"""A GOA planning cycle's whole swarm compiled (numba): the initial evaluation, every
position update of eq. (7) with c from eq. (8), each evaluation of eq. (12) and the
target, in one call instead of a Python round per iteration.

:func:`cycle_swarm` is ``goa.GOASwarm(...).run(L)`` with the GOA planner's objective
(``core.GOAPlanner.objective`` of ``candidates(U)``): the same kernels, called in the same
order on the same arrays (``goa_kernels.goa_update``, ``kernels.square_to_disc``,
``kernels.max_step``, ``kernels.evaluate``), NaN fitness as +inf, the target replaced only
by a strictly better agent (the first of the best). It gives up (``ok`` False, nothing
changed) where the Python objective would leave the cycle's culled rows (a swarm beyond
the step disc, not finite): services/planner/cycle_swarm.py then runs the Python swarm.
tests/planner/test_cycle_swarm.py compares both, bit for bit.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .goa_kernels import goa_update
from .kernels import evaluate, max_step, square_to_disc


@njit(cache=True)
def _first_min(f):
    """np.argmin of a NaN-free f: the first of the least."""
    i = 0
    for j in range(1, f.shape[0]):
        if f[j] < f[i]:
            i = j
    return i


@njit(cache=True)
def _fitness(U, disc, p, step, culled, reach_max, goal, Kh, K, cont, start, count, copy,
             par, r2, fence, fence_cont, fence_check, fence_here, R, sm, eps_step, lam1, lg,
             lambda1, lambda2, arrive, has_arrive, flee, m_obj, box_region, fast):
    """Eq. (12) of GOA coordinates U (N, 2) (NaN as +inf) and whether the cycle's rows
    hold for them (False: the Python objective would take other rows)."""
    if disc:
        C = square_to_disc(U, p, step)
    else:                                                  # p + step U
        C = np.empty_like(U)
        for i in range(U.shape[0]):
            for k in range(2):
                C[i, k] = p[k] + step * U[i, k]
    reach = max_step(C, p)
    if not math.isfinite(reach) or (culled and not reach <= reach_max):
        return np.empty(0), False
    f = evaluate(C, p, goal, Kh, K, cont, start, count, copy, par, r2, fence, fence_cont,
                 fence_check, fence_here, R, sm, eps_step, lam1, lg, lambda1, lambda2,
                 arrive, has_arrive, flee, m_obj, box_region, step, fast)[0]
    for i in range(f.shape[0]):
        if f[i] != f[i]:
            f[i] = np.inf
    return f, True


@njit(cache=True)
def cycle_swarm(X, cs, lb, ub, pairs, norm, f_attr, l_attr, fast, disc, p, step, culled,
                reach_max, goal, Kh, K, cont, start, count, copy, par, r2, fence,
                fence_cont, fence_check, fence_here, R, sm, eps_step, lam1, lg, lambda1,
                lambda2, arrive, has_arrive, flee, m_obj, box_region):
    """GOA from the initial population X (N, 2) with coefficients cs (L,): (positions,
    fitness, best_x, best_f, history (L + 1,), ok); ``fast``: shared.libm.matches_libm(). The
    arguments after ``reach_max`` are
    :func:`kernels.evaluate`'s (after C and p)."""
    hist = np.empty(cs.shape[0] + 1)
    args = (disc, p, step, culled, reach_max, goal, Kh, K, cont, start, count, copy, par,
            r2, fence, fence_cont, fence_check, fence_here, R, sm, eps_step, lam1, lg,
            lambda1, lambda2, arrive, has_arrive, flee, m_obj, box_region, fast)
    fit, ok = _fitness(X, *args)
    if not ok:
        return X, fit, X[0].copy(), np.inf, hist, False
    i = _first_min(fit)
    best_x, best_f = X[i].copy(), fit[i]
    hist[0] = best_f
    for it in range(cs.shape[0]):
        X = goa_update(X, best_x, cs[it], lb, ub, pairs, norm, f_attr, l_attr, fast)
        fit, ok = _fitness(X, *args)
        if not ok:
            return X, fit, best_x, best_f, hist, False
        i = _first_min(fit)
        if fit[i] < best_f:                                # strict: a better agent only
            best_x, best_f = X[i].copy(), fit[i]
        hist[it + 1] = best_f
    return X, fit, best_x, best_f, hist, True
