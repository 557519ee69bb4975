"""The numpy version of goa-mpc's cost (``Problem.cost`` before it was compiled) and of
the evasive candidates (``trajectory.evasive_knots`` before they were built at once): the
references that tests/planner/test_goa_mpc_kernels.py holds the compiled kernels
(services/planner/goa_mpc/kernels.py) and the new builder to, bit for bit."""
from __future__ import annotations

import math

import numpy as np

from services.planner.goa_mpc.problem import PENALTY, Problem, phi
from services.planner.obstacles import blind_depth, ttc


def cost(pb: Problem, U: np.ndarray, full: bool = False):
    """Scores (N,) of encoded knots U (N, 2K); ``full``: (scores, Q, Vw, violation)."""
    o, lim, R = pb.opt, pb.lim, pb.R
    X = lim.decode(U)
    Q, Vw = lim.rollout(X)
    dm = pb.pred.sdf(Q) - R                                  # (N, J)
    dw = pb.wall_clearance(Q)
    clr = np.minimum(dm, dw)
    g = pb.fade(Q)
    deficit = (np.maximum(pb.margin * g - dm, 0.0)           # hard constraint: movers
               + o.static_violation_weight * np.maximum(pb.smargin * g - dw, 0.0))  # walls
    if pb.exact is not None:                                 # what the guard would refuse
        floor = min(pb.exact_floor, pb.exact_now)          # (it checks the next period)
        deficit[:, 0] += o.static_violation_weight * np.maximum(
            floor - (pb.exact_first(Q) - R), 0.0)
    if pb.cone is not None:                                  # not where it cannot see
        deficit = deficit + np.maximum(blind_depth(Q - lim.p, pb.cone) - pb.blind_tol, 0.0)
    viol = (deficit * pb.gam).sum(axis=1) / R
    K, L, soft = lim.K, pb.L, pb.soft
    Vq = np.minimum(pb.route.value(Q[:, pb.kn].reshape(-1, 2)).reshape(len(U), K), pb.V0 + 2 * L)
    prog = 0.5 * (Vq[:, -1] + Vq.mean(axis=1)) / L
    clear = (g * (phi(dm, soft) + phi(dw, soft))).mean(axis=1)
    if len(pb.movers):
        tau = ttc(Q[:, -1, None] - pb.CT[None], Vw[:, -1, None] - pb.movers.v[None], pb.r_ttc[None])
        risk = np.exp(-tau / pb.T).max(axis=1)
    else:
        risk = np.zeros(len(U))
    vmax = lim.vmax
    scale = np.array([max(vmax, 1e-12), lim.wmax if lim.uni else max(vmax, 1e-12)])
    first = (np.array([float(np.hypot(*lim.v0)), lim.omega]) if lim.uni else lim.v0)
    dX = np.diff(np.concatenate([np.broadcast_to(first, (len(U), 1, 2)), X], 1), axis=1) / scale
    gk = pb.fade(Q[:, pb.kn]) if o.smooth_goal_fade else np.ones((len(U), K))
    smooth = (gk[..., None] * dX ** 2).sum(axis=(1, 2)) / K
    speed_end = np.hypot(*Vw[:, -1].T) / max(vmax, 1e-12)
    term = speed_end * phi(clr[:, -1], soft)
    Jc = (o.w_progress * prog + o.w_ttc * risk + o.w_clear * clear
          + o.w_smooth * smooth + o.w_terminal * term)
    f = np.where(viol > 0.0, PENALTY * (1.0 + viol) + Jc, Jc)
    return (f, Q, Vw, viol) if full else f


def evasive_knots(a0: float, K: int, E: int, vmax: float, vmin: float, wmax: float,
                  uni: bool) -> list[np.ndarray]:
    """Evasive candidates, each (K, 2) knots about the route's direction a0 (rad): a fan
    of E directions, denser ahead, at full speed; and (E > 0) straight back plus
    step-aside-then-stop (one or two knots sideways, then 0) for a holonomic robot, or
    arcs aside that end stopped for a unicycle (knots (v, omega))."""
    rows = []
    u = np.linspace(-1.0, 1.0, E + 2)[1:-1] if E else np.zeros(0)
    for a in a0 + math.pi * np.sign(u) * np.abs(u) ** 1.5:    # a fan, denser ahead
        if uni:
            rows.append(np.tile([vmax if abs(a - a0) < math.pi / 2 else vmin,
                                 wmax * math.sin(a - a0)], (K, 1)))
        else:
            rows.append(np.tile(vmax * np.array([math.cos(a), math.sin(a)]), (K, 1)))
    if E and not uni:
        rows.append(np.tile(-vmax * np.array([math.cos(a0), math.sin(a0)]), (K, 1)))
        for a in a0 + np.array([-0.5, 0.5, -0.25, 0.25]) * math.pi:   # step aside, then stop
            for run in (1, 2):
                row = np.zeros((K, 2))
                row[:run] = vmax * np.array([math.cos(a), math.sin(a)])
                rows.append(row)
    elif E:                                                   # unicycle: arc aside, then stop
        for w in (-wmax, -0.5 * wmax, 0.5 * wmax, wmax):
            for run in (1, 2):
                row = np.zeros((K, 2))
                row[:run] = (vmax, w)
                rows.append(row)
    return rows
