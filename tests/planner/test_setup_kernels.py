"""The compiled set-up of a planning cycle (services/planner/setup_kernels.py, the shared
track table of obstacle_table.py) against the numpy code it replaced
(tests/planner/setup_reference.py), bit for bit: random sets in m and cm, no, one and
many obstacles, still and moving ones, fence, inflation, NaN and inf rows."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from services.planner import obstacle_table
from services.planner.obstacle_set import ObstacleSet
from services.planner.obstacles import Movers
from shared.messages import Bounds, ObstacleList, TrackedObstacle

from . import setup_reference as ref
from .test_obstacles_kernel import same


def _obstacle(rng, i: int, scale: float, bad: bool = False) -> TrackedObstacle:
    box = bool(rng.random() < 0.5)
    cov = rng.normal(0, 0.1 * scale, (2, 2))
    vcov = rng.normal(0, 0.2 * scale, (2, 2))
    still = rng.random() < 0.3
    f = dict(id=i, x=float(rng.uniform(-5, 5) * scale), y=float(rng.uniform(-5, 5) * scale),
             vx=0.0 if still else float(rng.normal() * scale),
             vy=0.0 if still else float(rng.normal() * scale),
             pos_cov=(cov @ cov.T).ravel().tolist(),
             vel_cov=[0.0] * 4 if still and rng.random() < 0.5 else (vcov @ vcov.T).ravel().tolist(),
             shape="box" if box else "circle", radius=float(rng.uniform(0.1, 1) * scale),
             length=float(rng.uniform(0.1, 2) * scale) if box else 0.0,
             width=float(rng.uniform(0.1, 2) * scale) if box else 0.0,
             theta=float(rng.uniform(-3, 3)), motion=str(rng.choice(["static", "moving"])),
             hits=int(rng.integers(0, 6)), confirmed=bool(rng.random() < 0.7))
    if bad:                                                          # not validated: NaN, inf
        field = str(rng.choice(["x", "vy", "radius", "length", "theta"]))
        f[field] = float(rng.choice([np.nan, np.inf, -np.inf]))
        return TrackedObstacle.model_construct(**f)
    return TrackedObstacle(**f)


def _message(rng, scale: float, M: int, bad: bool = False) -> ObstacleList:
    obs = [_obstacle(rng, i, scale, bad and i == M - 1) for i in range(M)]
    return ObstacleList(stamp=1.0, obstacles=obs)


def _set(rng, scale: float, M: int, bad: bool = False, fence: bool = False,
         sigma: float = 1.0) -> ObstacleSet:
    fb = Bounds(xmin=-6 * scale, xmax=6 * scale, ymin=-4 * scale, ymax=6 * scale) if fence else None
    return ObstacleSet.from_message(_message(rng, scale, M, bad), 1.4, sigma=sigma,
                                    cap=0.5 * scale, manoeuvre=0.3, fence=fb)


SCENES = [(scale, M, bad) for scale in (1.0, 100.0) for M in (0, 1, 2, 12) for bad in (False, True)
          if M or not bad]
FIELDS = ("cc", "cr", "cv", "cvar", "bc", "bh", "bt", "bv", "bvar")


def same_prepared(a, b) -> None:
    assert (a.T, a.nc, a.nb, a.still, a.finite) == (b.T, b.nc, b.nb, b.still, b.finite)
    assert same(np.float64(a.r_max), np.float64(b.r_max))
    for name in ("cc", "cr", "bc", "bh", "bt", "bi"):
        assert same(np.asarray(getattr(a, name), float), np.asarray(getattr(b, name), float)), name
    for x, y in zip(a._c + a._b + a._b_r + a._rows(), b._c + b._b + b._b_r + b._rows()):
        assert same(np.ascontiguousarray(x), np.ascontiguousarray(y))


def test_a_list_is_read_once_and_shared(monkeypatch):
    rng = np.random.default_rng(1)
    msg = _message(rng, 1.0, 5)
    reads = []
    real = obstacle_table.read
    monkeypatch.setattr(obstacle_table, "read", lambda m: reads.append(m) or real(m))
    ObstacleSet.from_message(msg, 1.0)
    Movers.from_message(msg, 1.0)                                    # the guard's read: the same
    ObstacleSet.from_message(msg, 2.0, use_unconfirmed=False)
    assert reads == [msg]
    other = msg.model_copy()                                         # another message: read again
    ObstacleSet.from_message(other, 1.0)
    assert len(reads) == 2 and reads[1] is other
    np.testing.assert_array_equal(obstacle_table.table(msg), real(msg))
    assert not obstacle_table.table(msg).flags.writeable
    msg.obstacles.append(_obstacle(rng, 9, 1.0))                     # a longer list: read again
    assert len(obstacle_table.table(msg)) == 6 and len(reads) == 3


@pytest.mark.parametrize("scale, M, bad", SCENES)
def test_obstacle_set_from_the_table_is_the_numpy_one(scale, M, bad):
    rng = np.random.default_rng(int(scale) + 10 * M + bad)
    for trial in range(10):
        msg = _message(rng, scale, M, bad)
        for unconf in (True, False):
            kw = dict(sigma=1.5, cap=0.4 * scale, use_unconfirmed=unconf, manoeuvre=0.2,
                      fence=Bounds(xmin=-9, xmax=9, ymin=-9, ymax=9))
            got, want = ObstacleSet.from_message(msg, 1.7, **kw), ref.from_message(msg, 1.7, **kw)
            for name in FIELDS:
                assert same(getattr(got, name), getattr(want, name)), (trial, name)
            assert got._spd is not None and all(
                same(a, np.hypot(*v.T)) for a, v in zip(got.speeds(), (want.cv, want.bv)))
            assert same(got.fence, want.fence)


@pytest.mark.parametrize("scale, M, bad", SCENES)
def test_surface_distances_and_the_closing_check_are_the_numpy_ones(scale, M, bad):
    rng = np.random.default_rng(100 + int(scale) + 10 * M + bad)
    outcomes = set()
    for trial in range(20):
        obs = _set(rng, scale, M, bad)
        p = rng.uniform(-5, 5, 2) * scale
        dc, db = obs.surface(p)[1:]
        with np.errstate(invalid="ignore"):                          # cos, sin of inf
            rc, rb = ref.surface(obs, p)
        assert same(dc, rc) and same(db, rb), trial
        for reach in (0.5 * scale, 3.0 * scale, 20.0 * scale):
            vr = rng.normal(0, scale, 2) * (trial % 3 != 0)
            speed = 0.1 * scale * float(rng.choice([0.0, 1.0, 10.0]))
            got = obs.closing(p, reach, vr, speed)
            with np.errstate(invalid="ignore"):
                assert got == ref.closing(obs, p, reach, vr, speed), (trial, reach)
            outcomes.add(got)
    if M == 12 and not bad:
        assert outcomes == {True, False}                             # both outcomes were tested


@pytest.mark.parametrize("scale, M, bad", SCENES)
@pytest.mark.parametrize("fence", [False, True])
def test_prepared_sets_are_the_numpy_ones(scale, M, bad, fence):
    rng = np.random.default_rng(200 + int(scale) + 10 * M + bad + 7 * fence)
    for trial in range(6):
        obs = _set(rng, scale, M, bad, fence, sigma=[0.0, 1.0][trial % 2])
        t = np.concatenate([[0.05], 0.1 * np.arange(1, 11)])
        with np.errstate(invalid="ignore"):                          # inf x 0 in the reference
            same_prepared(obs.prepare(t), ref.prepare(obs, t))
            extra = rng.uniform(0, 0.5, len(t))
            same_prepared(obs.prepare(t, extra), ref.prepare(obs, t, extra))
            got, moving = obs.prepare_cycle(t)
            want, moving_ref = ref.prepare_cycle(obs, t)
            assert moving == moving_ref
            same_prepared(got, want)
    obs = _set(rng, scale, M, bad, fence, sigma=0.0)
    obs = replace(obs, cv=np.zeros_like(obs.cv), bv=np.zeros_like(obs.bv))   # nothing moves
    got, moving = obs.prepare_cycle(np.array([0.05, 0.1, 0.2]))
    assert not moving and got.T == 1
    with np.errstate(invalid="ignore"):
        same_prepared(got, ref.prepare_cycle(obs, np.array([0.05, 0.1, 0.2]))[0])


@pytest.mark.parametrize("scale, M, bad", SCENES)
def test_the_straight_checks_set_along_the_way_is_the_subsets(scale, M, bad):
    rng = np.random.default_rng(300 + int(scale) + 10 * M + bad)
    for trial in range(10):
        obs = _set(rng, scale, M, bad, fence=trial % 2 == 0)
        a, b = rng.uniform(-5, 5, (2, 2)) * scale
        reach = float(rng.uniform(0, 3)) * scale
        order, nco, vmax = obs.along_indices(a, b, reach)
        sub = ref.along(obs, a, b, reach)
        assert len(order) == len(sub) and nco == len(sub.cr)
        assert same(np.float64(vmax), np.float64(sub.max_speed()))
        if not len(sub):
            continue
        t = np.array([0.125, 0.375, 0.5])
        half = np.array([0.125, 0.125, 0.0])
        with np.errstate(invalid="ignore"):
            same_prepared(obs.prepare_only(order, nco, t, half), ref.prepare(sub, t, half))


@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_the_guards_moving_tracks_are_the_selected_ones(scale):
    from .guard_reference import movers_from_message

    rng = np.random.default_rng(400 + int(scale))
    for trial in range(40):
        msg = _message(rng, scale, int(rng.integers(0, 12)), bad=trial % 5 == 0)
        for unconf, hits in ((True, 0), (False, 3)):
            got = Movers.from_message(msg, 1.25, use_unconfirmed=unconf, velocity_hits=hits,
                                      moving_only=True)
            want = movers_from_message(msg, 1.25, use_unconfirmed=unconf, velocity_hits=hits)
            want = want.select(~want.static) if len(want) else want
            assert not got.static.any()
            for name in ("c", "v", "h", "theta", "r", "var_p", "var_v", "static"):
                assert same(np.asarray(getattr(got, name)), np.asarray(getattr(want, name))), (trial, name)
