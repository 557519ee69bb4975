"""goa-mpc's compiled cost (services/planner/goa_mpc/kernels.py) against its numpy version
(tests/planner/goa_mpc_reference.py), bit for bit: the problems of running episodes in cm
and in m, holonomic and unicycle, with and without static points, a blind sector, an
acceleration limit, and random knots (the swarm's bounds, corners and the centre)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from services.planner.base import make_planner
from services.planner.goa_mpc.problem import Problem
from shared import messages as m
from tests.planner import goa_mpc_reference as ref

R_CM, V_CM = 1.5, 5.0          # the paper's robot, cm


def _scene(rng, s: float):
    """12 tracks (5 moving, circles and boxes) about (50, 50) s, a wall of 80 returns."""
    obs = [m.TrackedObstacle(id=0, x=58.0 * s, y=50.0 * s, radius=4.0 * s, shape="circle")]
    while len(obs) < 12:
        x, y = rng.uniform(35, 65, 2)
        if math.hypot(x - 50, y - 50) < 7:
            continue
        v = rng.uniform(-2.5, 2.5, 2) * s if len(obs) > 6 else np.zeros(2)
        motion = "moving" if v.any() else "static"
        cov = [0.04 * s * s, 0.0, 0.0, 0.04 * s * s]
        if rng.uniform() < 0.5:
            obs.append(m.TrackedObstacle(id=len(obs), x=x * s, y=y * s, vx=v[0], vy=v[1], motion=motion,
                                         radius=float(rng.uniform(1.5, 3.0)) * s, shape="circle",
                                         pos_cov=cov, vel_cov=cov, hits=5))
        else:
            L, W = rng.uniform(3, 6), rng.uniform(2, 3)
            obs.append(m.TrackedObstacle(id=len(obs), x=x * s, y=y * s, vx=v[0], vy=v[1], motion=motion,
                                         shape="box", length=L * s, width=W * s,
                                         radius=0.5 * math.hypot(L, W) * s,
                                         theta=float(rng.uniform(0, math.pi)), pos_cov=cov,
                                         vel_cov=cov, hits=5))
    ys = np.linspace(38.0, 62.0, 80) * s
    wall = np.stack([np.full_like(ys, 61.0 * s), ys], 1).tolist()
    return obs, wall


def _problems(s: float, drive: str, points: bool, fov: bool, accel: bool, n: int = 6):
    """The Problems of n cycles of goa-mpc creeping through one scene (scale s: 1 cm, 0.01 m)."""
    rng = np.random.default_rng(int(100 * s) + 7 * points + 3 * fov + (drive == "unicycle"))
    pl = make_planner("goa-mpc")
    obs, wall = _scene(rng, s)
    B = m.Bounds(xmin=0.0, xmax=100.0 * s, ymin=0.0, ymax=100.0 * s)
    tgt = m.Target(stamp=0.0, x=90.0 * s, y=50.0 * s, tolerance=2.0 * s)
    unit = "cm" if s == 1.0 else "m"
    out = []
    for i in range(n):
        t = 0.1 * i
        p = np.array([50.0 + 0.3 * i, 50.0]) * s
        extra = {}
        if fov:
            extra = {"sensor_pose": m.Pose2D(x=float(p[0]), y=float(p[1]), theta=0.1),
                     "fov": [-2.0, 2.0], "range_max": 40.0 * s}
        ol = m.ObstacleList(stamp=t, seq=i, obstacles=obs, static_points=wall if points else [],
                            unit=unit, **extra)
        od = m.Odometry(stamp=t, seq=i, x=float(p[0]), y=float(p[1]), vx=1.0 * s, vy=0.5 * s,
                        radius=R_CM * s, max_speed=V_CM * s, dt=0.1, geofence=B, unit=unit,
                        drive=drive, theta=0.3, omega=0.2, max_accel=20.0 * s if accel else 0.0)
        pl.plan(t, od, tgt, ol)
        pb = pl.last[0].__self__
        assert isinstance(pb, Problem)
        out.append(pb)
    return out


def _knots(rng, K: int, n: int = 40) -> np.ndarray:
    U = rng.uniform(-1.0, 1.0, (n, 2 * K))
    U[0] = 0.0
    U[1] = 1.0
    U[2] = -1.0
    U[3, ::2] = 1.0
    U[3, 1::2] = -1.0
    U[4] = rng.choice([-1.0, 0.0, 1.0], 2 * K)
    return U


CASES = [(s, d, pts, fov, acc) for s in (1.0, 0.01) for d in ("holonomic", "unicycle")
         for pts, fov, acc in ((False, False, False), (True, True, True))]


@pytest.mark.parametrize("s, drive, points, fov, accel", CASES)
def test_compiled_cost_has_the_bits_of_numpy(s, drive, points, fov, accel):
    rng = np.random.default_rng(11)
    pbs = _problems(s, drive, points, fov, accel)
    assert (pbs[-1].cone is not None) == fov
    assert (len(pbs[-1].pred.pairs[0]) > 0)                      # movers near enough to matter
    seen_viol = seen_ok = 0
    for pb in pbs:
        U = np.vstack([_knots(rng, pb.lim.K), pl_agents(pb)])
        f, Q, Vw, viol = pb.cost(U, full=True)
        f0, Q0, Vw0, viol0 = ref.cost(pb, U, full=True)
        assert np.array_equal(Q, Q0) and np.array_equal(Vw, Vw0)
        assert np.array_equal(viol, viol0)
        assert np.array_equal(f, f0)
        assert np.array_equal(pb.cost(U), f0)
        seen_viol += int((viol > 0).sum())
        seen_ok += int((viol == 0).sum())
    assert seen_viol and seen_ok                                 # both branches were checked


def pl_agents(pb: Problem) -> np.ndarray:
    """Knots near the route's: small moves about the centre of the box."""
    return np.clip(np.random.default_rng(3).normal(0.0, 0.3, (8, 2 * pb.lim.K)), -1, 1)


def test_compiled_cost_without_movers_or_route():
    """No movers (risk 0), no pairs, a route without a grid (straight distance)."""
    pb = _problems(0.01, "holonomic", True, False, False, n=2)[-1]
    pb.movers = pb.movers.select(np.zeros(len(pb.movers), bool))
    pb.pred = pb.movers.predict(pb.lim.dt * np.arange(1, pb.lim.J + 1),
                                np.zeros((pb.lim.J, 0))).prune(pb.lim.p, np.ones(pb.lim.J), 1.0)
    pb.CT, pb.r_ttc = pb.pred.C[-1], pb.R + pb.margin + pb.movers.extent
    pb.route.ctg = None
    pb._tables()
    U = _knots(np.random.default_rng(5), pb.lim.K)
    assert np.array_equal(pb.cost(U), ref.cost(pb, U))


@pytest.mark.parametrize("uni", [False, True])
def test_evasive_knots_are_the_reference_rows(uni):
    from services.planner.trajectory import evasive_knots
    rng = np.random.default_rng(9)
    for E in (0, 1, 2, 8, 13):
        for _ in range(5):
            a0, K = float(rng.uniform(-4, 4)), int(rng.integers(2, 9))
            vmax, wmax = float(rng.uniform(0.1, 5)), float(rng.uniform(0.5, 3))
            vmin = -0.3 * vmax if uni else 0.0
            new = evasive_knots(a0, K, E, vmax, vmin, wmax, uni)
            old = np.array(ref.evasive_knots(a0, K, E, vmax, vmin, wmax, uni)).reshape(-1, K, 2)
            assert new.shape == old.shape and np.array_equal(new, old)
