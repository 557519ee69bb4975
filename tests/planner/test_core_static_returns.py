"""GOA's ``options.goa.static_geometry``: static structure as the list's fitted static tracks
(the paper's method, the default) or as its static returns, in cm and in m."""
from __future__ import annotations

import numpy as np
import pytest

from services.planner.base import OptionsError, PlannerParams
from services.planner.core import GOAPlanner
from services.planner.obstacle_set import ObstacleSet, with_returns
from services.planner.obstacle_table import STATIC, table
from shared import messages as m

GAP = 3.0          # half width of the free gap, cm (robot radius 1.5 cm)


def planner(geometry: str | None, seed: int = 0) -> GOAPlanner:
    opts = {} if geometry is None else {"goa": {"static_geometry": geometry}}
    return GOAPlanner(PlannerParams(seed=seed, options=opts))


def wall_scene(s: float, seq: int = 0, t: float = 0.0, returns: bool = True) -> m.ObstacleList:
    """A wall x = 30 cm (scaled by s) from y = -30 to 30 with a gap |y| < GAP that its
    returns show free and the tracker's fitted static box covers; a mover far away."""
    ys = np.arange(-30.0, 30.01, 0.3)
    pts = [[30.0 * s, y * s] for y in ys if abs(y) >= GAP]
    box = m.TrackedObstacle(id=1, x=30.0 * s, y=0.0, shape="box", length=1.0 * s,
                            width=60.0 * s, radius=30.0 * s, motion="static")
    mover = m.TrackedObstacle(id=2, x=5.0 * s, y=80.0 * s, vx=1.0 * s, shape="circle",
                              radius=1.0 * s, motion="moving")
    return m.ObstacleList(stamp=t, seq=seq, obstacles=[box, mover], unit="cm" if s == 1 else "m",
                          static_points=pts if returns else [], static_sigma=0.02 * s)


def drive(pl: GOAPlanner, s: float, steps: int, returns: bool = True) -> np.ndarray:
    """The robot integrating its own commands from (0, 0) towards (60, 0) cm; its path."""
    p, path = np.zeros(2), [np.zeros(2)]
    fence = m.Bounds(xmin=-50 * s, xmax=100 * s, ymin=-100 * s, ymax=100 * s)
    for k in range(steps):
        t = 0.1 * k
        od = m.Odometry(stamp=t, seq=k, x=p[0], y=p[1], radius=1.5 * s, max_speed=5.0 * s,
                        dt=0.1, geofence=fence, unit="cm" if s == 1 else "m")
        res = pl.plan(t, od, m.Target(stamp=0.0, x=60.0 * s, y=0.0, tolerance=1.0 * s),
                      wall_scene(s, k, t, returns))
        if res.cmd.status == "arrived":
            break
        p = p + 0.1 * np.array([res.cmd.vx, res.cmd.vy])
        path.append(p)
    return np.array(path) / s


def length(path: np.ndarray) -> float:
    return float(np.hypot(*np.diff(path, axis=0).T).sum())


def through_gap(path: np.ndarray) -> bool:
    """Crossed the wall's line inside the gap."""
    return bool(np.any((path[:, 0] > 30.0) & (np.abs(path[:, 1]) < GAP)))


@pytest.mark.parametrize("s", [1.0, 0.01])
def test_returns_pass_a_gap_the_fitted_box_covers(s):
    ret = drive(planner("returns"), s, 160)
    assert through_gap(ret) and np.hypot(*(ret[-1] - [60.0, 0.0])) <= 1.0 + 1e-9
    wall = np.array(wall_scene(1.0).static_points)
    gap = min(np.hypot(*(wall - q).T).min() for q in ret)
    assert gap > 1.5                                  # never touched a return (radius 1.5 cm)
    trk = drive(planner("tracks"), s, 160)
    assert not through_gap(trk)                       # the box blocks it, or it goes round
    assert np.hypot(*(trk[-1] - [60.0, 0.0])) > 1.0 or length(trk) > 1.5 * length(ret)


def test_without_returns_the_static_tracks_stay():
    a, b = planner("returns"), planner("tracks")
    np.testing.assert_array_equal(drive(a, 1.0, 40, returns=False),
                                  drive(b, 1.0, 40, returns=False))


def test_the_default_is_tracks_and_ignores_the_returns():
    assert planner(None).opt.static_geometry == "tracks"
    np.testing.assert_array_equal(drive(planner(None), 1.0, 40),
                                  drive(planner(None), 1.0, 40, returns=False))


def test_a_bad_geometry_names_the_field():
    with pytest.raises(OptionsError, match="options.goa.static_geometry"):
        planner("grid")


def test_with_returns_replaces_static_rows_by_still_circles():
    ol = wall_scene(1.0)
    R = np.array([[1.0, 2.0, 0.1], [3.0, 4.0, 0.0]])
    A = with_returns(table(ol), R)
    assert (A[:, STATIC] == 0).sum() == 1 and len(A) == 3        # the mover, then 2 returns
    got = ObstacleSet.from_message(ol, 0.0, returns=R)
    assert len(got.bt) == 0 and len(got.cr) == 3
    np.testing.assert_array_equal(got.cc[1:], R[:, :2])
    np.testing.assert_array_equal(got.cr[1:], R[:, 2])
    assert not np.any(got.cv[1:]) and not np.any(got.cvar[1:])
    fixed, moving = got.split_static()
    assert len(fixed) == 2 and len(moving) == 1


def test_returns_behind_the_laser_are_remembered():
    pl = planner("returns")
    pl.rescale(m.Odometry(stamp=0.0, x=0.0, y=0.0, radius=1.5, max_speed=5.0, dt=0.1))
    pose = m.Pose2D(x=0.0, y=0.0, theta=0.0)
    fov = [-0.75 * np.pi, 0.75 * np.pi]                       # blind behind (x < 0)
    first = m.ObstacleList(stamp=0.0, seq=0, static_points=[[5.0, 0.0], [-5.0, 0.0]],
                           static_sigma=0.1, sensor_pose=pose, fov=fov, range_max=50.0)
    turned = m.ObstacleList(stamp=0.1, seq=1, static_points=[[0.0, 5.0]], static_sigma=0.1,
                            sensor_pose=pose.model_copy(update={"theta": np.pi}), fov=fov,
                            range_max=50.0)
    pl._returns(first)
    got = pl._returns(turned)                                 # (5, 0) is now behind it
    assert sorted(map(tuple, got[:, :2].tolist())) == [(0.0, 5.0), (5.0, 0.0)]
    assert got[1, 2] == 0.1                                   # remembered: the list's sigma
