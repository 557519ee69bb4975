"""The picture of a run: every mark in the legend, axes with the unit, sizes relative to
the robot (a scene in cm and the same scene in m draw alike)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from services.compose import build_cores  # noqa: E402
from services.viewer.draw import draw_world, save_picture  # noqa: E402
from shared.scenario import load_scenario  # noqa: E402
from tests.conftest import SCENARIOS  # noqa: E402


def _mid_run(name: str, steps: int = 30):
    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    world, sensing, tracking, plan = build_cores(sc, 1)
    obstacles = scan = out = None
    trail = []
    for _ in range(steps):
        truth, odom, target = world.truth(), world.odom(), world.target()
        trail.append((odom.x, odom.y))
        s = sensing.scan(truth)
        if s is not None:
            scan = s
            tracking.set_robot(odom)
            res = tracking.step(s)
            if res is not None:
                obstacles = res.obstacles
        out = plan.plan(odom.stamp, odom, target, obstacles)
        world.step(out.cmd.vx, out.cmd.vy, cmd_status=out.cmd.status)
    return world.truth(), scan, obstacles, trail, out


def test_every_mark_is_in_the_legend_and_the_axes_say_the_unit():
    truth, scan, obstacles, trail, out = _mid_run("mixed20-15")
    from shared import messages as m
    extra = [m.TrackedObstacle(id=900, x=60.0, y=60.0, vx=3.0, vy=-1.0, radius=2.0, motion="moving",
                               pos_cov=[1.0, 0.2, 0.2, 0.5]),
             m.TrackedObstacle(id=901, x=30.0, y=80.0, radius=1.0, confirmed=False),
             m.TrackedObstacle(id=902, x=90.0, y=20.0, radius=3.0, motion="static")]
    obstacles = obstacles.model_copy(update={"obstacles": [*obstacles.obstacles, *extra],
                                             "static_points": [[10.0, 10.0], [11.0, 10.5]]})
    fig, ax = plt.subplots()
    try:
        draw_world(ax, truth=truth, scan=scan, obstacles=obstacles, trail=trail,
                   debug=out.debug, title="mixed20-15, seed 1")
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        for want in ("arena", "obstacle, static (truth)", "obstacle, moving (truth)", "robot",
                     "target", "goal tolerance", "path", "start", "laser returns",
                     "sensor range", "moving track", "static track", "tentative track",
                     "track position, 2 sigma", "static returns (tracker)"):
            assert want in labels, (want, labels)
        if out.debug is not None and out.debug.swarm:
            assert any("candidates" in x for x in labels)
        assert ax.get_xlabel() == "x [cm]" and ax.get_ylabel() == "y [cm]"
        assert ax.get_title() == "mixed20-15, seed 1"
    finally:
        plt.close(fig)


def test_marks_scale_with_the_robot(tmp_path):
    truth, scan, obstacles, trail, out = _mid_run("static30", steps=5)
    shrunk = truth.model_copy(update={
        "unit": "m",
        "bounds": truth.bounds.model_copy(update={k: v * 0.01 for k, v in truth.bounds.model_dump().items()}),
        "robot": truth.robot.model_copy(update={"x": truth.robot.x * 0.01, "y": truth.robot.y * 0.01,
                                                "radius": truth.robot.radius * 0.01}),
        "target": truth.target.model_copy(update={"x": truth.target.x * 0.01, "y": truth.target.y * 0.01,
                                                  "tolerance": truth.target.tolerance * 0.01}),
        "obstacles": [o.model_copy(update={"x": o.x * 0.01, "y": o.y * 0.01, "radius": o.radius * 0.01,
                                           "width": o.width * 0.01, "height": o.height * 0.01})
                      for o in truth.obstacles]})
    limits = []
    for t in (truth, shrunk):
        fig, ax = plt.subplots()
        try:
            draw_world(ax, truth=t)
            limits.append((ax.get_xlim(), ax.get_ylim()))
        finally:
            plt.close(fig)
    (xa, ya), (xb, yb) = limits
    assert xb == pytest.approx((xa[0] * 0.01, xa[1] * 0.01)) and yb == pytest.approx((ya[0] * 0.01, ya[1] * 0.01))
    assert save_picture(tmp_path / "m.png", truth=shrunk).stat().st_size > 0
