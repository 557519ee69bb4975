"""The view's pure conversion: units, frames, tracks, plots."""
from __future__ import annotations

import math

import pytest

from services.foxglove import core
from services.viewer.draw import scan_points
from shared import messages as m

from .wsclient import protobuf_class


def pb(msg):
    """A Foxglove message as its protobuf (what a client decodes), or a plot dict as is."""
    if isinstance(msg, dict):
        return msg
    schema = type(msg).get_schema()
    return protobuf_class(schema.name, bytes(schema.data)).FromString(msg.encode())


def conv(outputs):
    return [(name, pb(msg)) for name, msg in outputs]


def _truth(unit: str, k: float) -> m.WorldTruth:
    """One world, its lengths multiplied by ``k`` (1 in metres, 100 in cm)."""
    return m.WorldTruth(
        stamp=1.5, seq=15, unit=unit,
        bounds=m.Bounds(xmin=0, xmax=4 * k, ymin=0, ymax=3 * k),
        robot=m.RobotTruth(x=1 * k, y=1 * k, vx=0.1 * k, radius=0.1 * k),
        target=m.TargetTruth(x=3 * k, y=2 * k, tolerance=0.05 * k),
        obstacles=[m.ObstacleTruth(id=0, shape="circle", x=2 * k, y=1 * k, radius=0.2 * k),
                   m.ObstacleTruth(id=1, shape="rect", x=1 * k, y=2 * k, width=0.4 * k,
                                   height=0.2 * k, theta=0.5, moving=True, vx=0.1 * k)])


def _odom(unit: str, k: float, x=1.0, y=1.0, theta=0.0, vx=0.3, vy=0.4) -> m.Odometry:
    return m.Odometry(stamp=1.5, seq=15, unit=unit, x=x * k, y=y * k, theta=theta, vx=vx * k,
                      vy=vy * k, radius=0.1 * k, max_speed=1.0 * k, dt=0.1)


def _points(update) -> list[float]:
    """x, y of every line point of every entity, flat."""
    return [v for e in update.entities for ln in e.lines for p in ln.points for v in (p.x, p.y)]


def test_same_scene_in_cm_and_in_m():
    (ch_m, up_m), = conv(core.ViewCore().on_truth(_truth("m", 1.0)))
    (ch_c, up_c), = conv(core.ViewCore().on_truth(_truth("cm", 100.0)))
    assert ch_m == ch_c == core.CH_WORLD
    assert _points(up_c) == pytest.approx(_points(up_m))
    corners = [(p.x, p.y) for p in up_m.entities[0].lines[0].points]
    assert corners == [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0), (0.0, 3.0)]  # the arena, m
    ids = [e.id for e in up_m.entities]
    assert ids == ["arena", "obstacle/0", "obstacle/1", "target"]
    cyl = up_c.entities[1].cylinders[0]
    assert (cyl.size.x, cyl.pose.position.x) == pytest.approx((0.4, 2.0))   # 20 cm radius -> 0.4 m wide
    cube = up_c.entities[2].cubes[0]
    assert (cube.size.x, cube.size.y) == pytest.approx((0.4, 0.2))
    assert up_c.entities[1].cylinders[0].color.a < 0.5   # truth is faint


@pytest.mark.parametrize("unit,k", [("m", 1.0), ("cm", 100.0)])
def test_scan_in_the_laser_frame_lands_on_the_world_points(unit, k):
    view = core.ViewCore()
    view.on_odom(_odom(unit, k, x=1.0, y=2.0, theta=0.7))
    ranges = [0.5 * k, math.inf, 0.0, 1.25 * k, 40.0 * k]
    scan = m.LaserScan(stamp=1.5, seq=15, unit=unit, angle_min=-1.0, angle_max=1.0,
                       angle_increment=0.5, range_min=0.05 * k, range_max=10.0 * k, ranges=ranges,
                       pose=m.Pose2D(x=1.05 * k, y=2.02 * k, theta=0.9))
    out = dict(conv(view.on_scan(scan)))
    fs, tf = out[core.CH_SCAN], out[core.CH_TF].transforms[0]
    assert fs.frame_id == "laser" and tf.parent_frame_id == core.ROBOT_FRAME and tf.child_frame_id == "laser"
    valid = [r for r in fs.ranges if not math.isnan(r)]
    assert valid == pytest.approx([0.5, 1.25])          # no return, invalid, beyond range: NaN
    # compose world -> robot (odometry) -> laser and project the valid beams
    ox, oy, ot = 1.0, 2.0, 0.7
    lx, ly = tf.translation.x, tf.translation.y
    lt = 2 * math.atan2(tf.rotation.z, tf.rotation.w)
    pts = []
    for i, r in enumerate(fs.ranges):
        if math.isnan(r):
            continue
        a = fs.start_angle + i * (fs.end_angle - fs.start_angle) / (len(fs.ranges) - 1)
        px, py = lx + r * math.cos(lt + a), ly + r * math.sin(lt + a)
        pts.append((ox + px * math.cos(ot) - py * math.sin(ot), oy + px * math.sin(ot) + py * math.cos(ot)))
    expect = (scan_points(scan) / k).ravel().tolist()
    assert [v for p in pts for v in p] == pytest.approx(expect)


def test_tracks_coloured_by_motion_with_arrows_and_ellipses():
    obs = m.ObstacleList(stamp=1.0, seq=10, unit="cm", obstacles=[
        m.TrackedObstacle(id=3, x=100, y=50, radius=10, pos_cov=[4.0, 0, 0, 1.0]),
        m.TrackedObstacle(id=7, x=200, y=50, radius=10, vx=30, vy=40, motion="moving"),
    ])
    (ch, up), = conv(core.ViewCore().on_obstacles(obs))
    assert ch == core.CH_TRACKS
    assert up.deletions and [e.id for e in up.entities] == ["track/3", "track/7"]
    static, moving = up.entities
    assert static.cylinders[0].color != moving.cylinders[0].color
    assert not static.arrows and len(moving.arrows) == 1
    arrow = moving.arrows[0]
    assert arrow.shaft_length + arrow.head_length == pytest.approx(0.5)    # 50 cm/s for 1 s
    xs = [p.x for p in static.lines[0].points]
    ys = [p.y for p in static.lines[0].points]
    assert (max(xs) - 1.0, max(ys) - 0.5) == pytest.approx((0.04, 0.02), abs=1e-6)  # 2 sigma, m


def test_ellipse_of_a_rotated_covariance():
    c, s = math.cos(0.3), math.sin(0.3)
    l1, l2 = 9.0, 1.0
    cov = [c * c * l1 + s * s * l2, c * s * (l1 - l2), c * s * (l1 - l2), s * s * l1 + c * c * l2]
    pts = core.ellipse(0.0, 0.0, cov, sigmas=1.0, n=4)
    assert pts[0] == pytest.approx((3 * c, 3 * s))
    assert pts[1] == pytest.approx((-1 * s, 1 * c))


def test_plots_in_metres_with_clearance_and_plan_time():
    view = core.ViewCore()
    view.on_truth(_truth("cm", 100.0))
    view.on_cmd(m.VelocityCommand(stamp=1.4, seq=14, plan_ms=12.5))
    out = dict(view.on_odom(_odom("cm", 100.0)))
    p = out[core.CH_PLOTS]
    assert p["speed"] == pytest.approx(0.5)
    assert p["plan_ms"] == 12.5
    # nearest: the rectangle's long side... or the circle at 1 m: 1 - 0.2 - 0.1 = 0.7 m
    assert p["clearance"] == pytest.approx(min(0.7, core.clearance(_truth("m", 1.0))))
    assert p["distance_to_target"] == pytest.approx(math.hypot(2.0, 1.0))
    assert set(p) <= set(core.PLOTS_SCHEMA["properties"])


def test_surface_distance_of_a_rotated_rectangle():
    o = m.ObstacleTruth(id=0, shape="rect", x=0, y=0, width=2, height=1, theta=math.pi / 2)
    assert core.surface_distance(0.0, 3.0, o) == pytest.approx(2.0)
    assert core.surface_distance(2.0, 0.0, o) == pytest.approx(1.5)
    assert core.surface_distance(0.1, 0.1, o) == 0.0


def test_swarm_and_chosen_point_in_metres():
    view = core.ViewCore()
    view.on_odom(_odom("cm", 100.0))
    dbg = m.PlanDebug(stamp=1.5, seq=15, planner="goa", mode="optimised",
                      swarm=[[110.0, 120.0], [130.0, 90.0]], fitness=[1.0, math.inf], chosen=[110.0, 120.0])
    (ch, up), = conv(view.on_plan_debug(dbg))
    assert ch == core.CH_PLAN
    swarm, chosen = up.entities
    assert [v for s in swarm.spheres for v in (s.pose.position.x, s.pose.position.y)] == pytest.approx([1.1, 1.2, 1.3, 0.9])
    assert swarm.spheres[0].color != swarm.spheres[1].color       # infeasible drawn apart
    assert (chosen.spheres[0].pose.position.x, chosen.spheres[0].pose.position.y) == pytest.approx((1.1, 1.2))


def test_every_output_encodes_with_its_schema():
    view = core.ViewCore()
    outs = view.on_truth(_truth("m", 1.0)) + view.on_odom(_odom("m", 1.0))
    for name, msg in outs:
        enc, sname, senc, data = core.schema_of(msg)
        assert core.encode(msg) and data
        assert (enc, senc) in (("protobuf", "protobuf"), ("json", "jsonschema"))


def test_the_layout_file_is_current_and_shows_every_channel():
    from services.foxglove.layout import DEFAULT, PLOTS, layout_json

    assert DEFAULT.read_text() == layout_json(), "regenerate: python -m services.foxglove.layout --write"
    text = layout_json()
    for ch in (core.CH_WORLD, core.CH_ROBOT, core.CH_TRACKS, core.CH_PLAN, core.CH_SCAN):
        assert f'"{ch}"' in text
    for field, _ in PLOTS:
        assert field in core.PLOTS_SCHEMA["properties"] and f"{core.CH_PLOTS}.{field}" in text


def test_world_updates_send_what_moved_and_everything_now_and_then():
    view = core.ViewCore(full_every=3)
    t0 = _truth("m", 1.0)
    moved = t0.model_copy(update={"stamp": 1.6, "obstacles": [
        t0.obstacles[0], t0.obstacles[1].model_copy(update={"x": 1.01})]})
    ids = []
    for t in (t0, moved, moved, moved):
        (_, up), = conv(view.on_truth(t))
        ids.append(([e.id for e in up.entities], bool(up.deletions)))
    assert ids[0] == (["arena", "obstacle/0", "obstacle/1", "target"], True)
    assert ids[1] == (["obstacle/1"], False)        # only the rectangle moved
    assert ids[2] == ([], False)                    # nothing moved
    assert ids[3] == (ids[0][0], True)              # the third after a full one is full again
