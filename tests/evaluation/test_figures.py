"""The evaluation figures: files written, figures closed, and what is drawn where."""
from __future__ import annotations

import dataclasses
import math

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D
from matplotlib.text import Text
from PIL import Image

from services.compose import run_episode
from services.evaluation import figures
from shared.scenario import scenario_from_dict

ORBIT = dict(kind="orbit", centre=[18.0, 10.0], radius=4.0, omega=0.8)


def small_scenario(**over):
    d = dict(name="figtest", units="cm", seed=3, bounds=dict(xmin=0, xmax=30, ymin=0, ymax=30),
             dt=0.1, time_limit=30, goal_tolerance=1.5,
             robot=dict(start=[4.0, 4.0], radius=1.0, max_speed=5.0),
             target=dict(at=[26.0, 24.0]),
             obstacles=[dict(shape="circle", radius=2.5, at=[13.0, 12.0]),
                        dict(shape="rect", width=6.0, height=2.0, theta_deg=30.0, at=[20.0, 20.0]),
                        dict(shape="circle", radius=1.5, motion=ORBIT)],
             sensor=dict(beams=180, range_max=15.0))
    d.update(over)
    return scenario_from_dict(d)


@pytest.fixture(scope="module")
def scenario():
    return small_scenario()


@pytest.fixture(scope="module")
def episode(scenario):
    return run_episode(scenario, keep_truth=True)


@pytest.fixture
def captured(monkeypatch):
    """The figures the module closes (still inspectable after plt.close)."""
    figs = []
    real_close = plt.close

    def close(fig=None):
        figs.append(fig)
        real_close(fig)

    monkeypatch.setattr(figures.plt, "close", close)
    return figs


def by_gid(fig, gid):
    ax = fig.axes[0]
    found = [a for a in ax.get_children() if a.get_gid() == gid]
    return found


def one(fig, gid):
    found = by_gid(fig, gid)
    assert len(found) == 1, f"{gid}: {len(found)} artists"
    return found[0]


def active_run_starts(commands):
    """First step of every run of GOA commands (not straight / arrived / idle / stale)."""
    out, prev = [], False
    for seq, _vx, _vy, status in commands:
        act = status not in ("straight", "arrived", "idle", "stale")
        if act and not prev:
            out.append(seq)
        prev = act
    return out


# --------------------------------------------------------------------------- trajectory
def test_trajectory_figure_file_and_path(scenario, episode, tmp_path, captured):
    out = figures.trajectory_figure(scenario, episode, tmp_path / "deep" / "traj.png")
    assert out == tmp_path / "deep" / "traj.png"
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 400 and im.size[1] > 400
    assert plt.get_fignums() == []
    fig = captured[-1]
    lc = one(fig, "robot-path")
    assert isinstance(lc, LineCollection)
    segs = lc.get_segments()
    xy = np.asarray([(x, y) for _, x, y in episode.trajectory])
    assert len(segs) == len(episode.trajectory) - 1
    np.testing.assert_allclose(segs[0][0], xy[0])
    np.testing.assert_allclose(segs[-1][1], xy[-1])
    t_end = episode.trajectory[-1][0] * scenario.dt
    c = np.asarray(lc.get_array())
    assert lc.norm.vmin == pytest.approx(0.0) and lc.norm.vmax == pytest.approx(t_end)
    assert c.min() >= 0.0 and c.max() <= t_end
    assert c.min() <= scenario.dt and c.max() >= t_end - scenario.dt
    assert np.all(np.diff(c) > 0)                                  # colour follows time
    cbar_labels = [a.get_ylabel() for a in fig.axes[1:]]
    assert any("s" in lab and "time" in lab for lab in cbar_labels)


def test_trajectory_markers_obstacles_and_title(scenario, episode, tmp_path, captured):
    figures.trajectory_figure(scenario, episode, tmp_path / "traj.png")
    fig = captured[-1]
    ax = fig.axes[0]
    start, target = one(fig, "start"), one(fig, "target")
    assert start.get_marker() == "h" and target.get_marker() == "s"
    np.testing.assert_allclose(np.ravel(start.get_xydata()), scenario.robot.start)
    np.testing.assert_allclose(np.ravel(target.get_xydata()), scenario.target.at)
    assert by_gid(fig, "target-trace") == []                       # the target does not move
    # moving obstacle 2: trace over every truth, arrow, final pose; static 0 and 1: none
    trace = one(fig, "trace-2")
    expect = np.asarray([(o.x, o.y) for tr in episode.truths for o in tr.obstacles if o.id == 2])
    np.testing.assert_allclose(trace.get_xydata(), expect)
    assert len(by_gid(fig, "arrow-2")) == 1
    for i in (0, 1):
        assert by_gid(fig, f"trace-{i}") == [] and by_gid(fig, f"arrow-{i}") == []
    last = {o.id: o for o in episode.truths[-1].obstacles}
    np.testing.assert_allclose(one(fig, "obstacle-2").center, (last[2].x, last[2].y))
    assert one(fig, "obstacle-2").get_facecolor() != one(fig, "obstacle-0").get_facecolor()
    # GOA take-overs at the robot's position where each run of GOA commands begins
    pos = {s: (x, y) for s, x, y in episode.trajectory}
    starts = active_run_starts(episode.commands)
    assert starts, "the test scenario should make GOA take over"
    np.testing.assert_allclose(one(fig, "takeover").get_xydata(), [pos[s] for s in starts])
    # title and units
    res = episode.result
    head = ax.get_title()
    for part in ("figtest", "goa", "seed 3", res["outcome"], f"{res['path_length']:.2f}"):
        assert part in head
    if res["arrival_time"] is not None:
        assert f"{res['arrival_time']:.2f} s" in head
    assert ax.get_xlabel() == "x (cm)" and ax.get_aspect() == 1.0
    b = one(fig, "bounds")
    assert (b.get_x(), b.get_y(), b.get_width(), b.get_height()) == (0, 0, 30, 30)


def test_trajectory_without_truths_draws_initial_obstacles(scenario, episode, tmp_path, captured):
    bare = dataclasses.replace(episode, truths=[])
    figures.trajectory_figure(scenario, bare, tmp_path / "bare.png", title="custom head")
    assert plt.get_fignums() == []
    fig = captured[-1]
    head = fig.axes[0].get_title()
    assert head.startswith("custom head") and "no truths" in head
    (cx, cy), r = ORBIT["centre"], ORBIT["radius"]
    x0 = (cx + r * math.cos(0.0), cy + r * math.sin(0.0))          # orbit phase 0 at t = 0
    np.testing.assert_allclose(one(fig, "obstacle-2").center, x0)
    assert by_gid(fig, "trace-2") == []


def test_moving_target_gets_its_trace(tmp_path, captured):
    sc = small_scenario(obstacles=[], target=dict(motion=dict(
        kind="trajectory", points=[[0.0, 20.0, 20.0], [2.0, 16.0, 22.0], [10.0, 14.0, 24.0]])))
    ep = run_episode(sc, keep_truth=True)
    figures.trajectory_figure(sc, ep, tmp_path / "mt.png")
    fig = captured[-1]
    tgt = np.asarray([(t.target.x, t.target.y) for t in ep.truths])
    np.testing.assert_allclose(one(fig, "target-trace").get_xydata(), tgt)
    np.testing.assert_allclose(np.ravel(one(fig, "target-start").get_xydata()), (20.0, 20.0))
    np.testing.assert_allclose(np.ravel(one(fig, "target").get_xydata()), tgt[-1])
    assert np.hypot(*(tgt[-1] - tgt[0])) > 1.0


# --------------------------------------------------------------------------- comparison
def rows_for(planner, outcomes, length0=130.0):
    return [dict(scenario="cmp", planner=planner, seed=i, outcome=o,
                 path_length=length0 + i if o == "success" else 40.0 + i,
                 arrival_time=30.0 + 0.5 * i if o == "success" else None, straight_distance=122.96)
            for i, o in enumerate(outcomes)]


def test_comparison_figure_with_a_planner_without_success(tmp_path, captured):
    rows = (rows_for("goa", ["success"] * 8 + ["collision", "timeout"])
            + rows_for("zero", ["collision"] * 3 + ["timeout"] * 2 + ["blocked"]))
    paper = {"goa": {"path_length": 144.34, "arrival_time": 32.02}}
    out = figures.comparison_figure(rows, tmp_path / "c" / "cmp.png", paper=paper)
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 600
    assert plt.get_fignums() == []
    fig = captured[-1]
    a_len, a_time, a_rate = fig.axes[:3]
    kids = {a.get_gid(): a for a in a_rate.get_children() if a.get_gid()}
    assert kids["success-goa"].get_height() == pytest.approx(0.8)
    assert kids["success-zero"].get_height() == 0.0
    assert kids["rate-zero"].get_text() == "0 %" and kids["rate-goa"].get_text() == "80 %"
    # every stack reaches 1 and the collision part of "zero" is 3 of 6
    tops = {}
    for bar in a_rate.patches:
        x = round(bar.get_x() + bar.get_width() / 2)
        tops[x] = max(tops.get(x, 0.0), bar.get_y() + bar.get_height())
        if x == 1 and bar.get_facecolor()[:3] == pytest.approx(plt.matplotlib.colors.to_rgb("tab:red")):
            assert bar.get_height() == pytest.approx(0.5)
    assert tops == {0: pytest.approx(1.0), 1: pytest.approx(1.0)}
    for ax, key in ((a_len, "path_length"), (a_time, "arrival_time")):
        gids = {a.get_gid(): a for a in ax.get_children() if a.get_gid()}
        assert "box-goa" in gids and "box-zero" not in gids
        assert isinstance(gids["no-successes-zero"], Text)
        star = gids["paper"]
        assert isinstance(star, Line2D)
        np.testing.assert_allclose(star.get_ydata(), [paper["goa"][key]])
        assert 0.0 < star.get_xdata()[0] < 1.0                     # beside goa's box
    # the box spans the successful runs only (130..137), not the failures' lengths
    box = next(a for a in a_len.get_children() if a.get_gid() == "box-goa")
    ys = box.get_path().vertices[:, 1]
    assert 130.0 <= ys.min() and ys.max() <= 137.0


def test_comparison_figure_bad_rows(tmp_path):
    with pytest.raises(ValueError):
        figures.comparison_figure([], tmp_path / "x.png")
    with pytest.raises(ValueError, match="planner"):
        figures.comparison_figure([{"outcome": "success"}], tmp_path / "x.png")
    assert plt.get_fignums() == []


def test_comparison_all_planners_without_success(tmp_path):
    out = figures.comparison_figure(rows_for("a", ["timeout"] * 2) + rows_for("b", ["collision"]),
                                    tmp_path / "none.png")
    assert out.exists() and plt.get_fignums() == []


# --------------------------------------------------------------------------- GIF
def test_gif_frames_limits():
    assert figures.gif_frames(10, 2) == [0, 2, 4, 6, 8, 9]
    long = figures.gif_frames(5000, 2)
    assert len(long) <= figures.GIF_MAX_FRAMES and long[0] == 0 and long[-1] == 4999
    assert figures.gif_frames(0, 2) == []


def test_episode_gif(scenario, episode, tmp_path):
    out = figures.episode_gif(scenario, episode, tmp_path / "g" / "ep.gif", fps=2, stride=12)
    assert plt.get_fignums() == []
    with Image.open(out) as im:
        assert im.format == "GIF" and im.size[0] == figures.GIF_WIDTH_PX
        n = im.n_frames
        first = np.asarray(im.convert("RGB"))
        im.seek(n - 1)
        last = np.asarray(im.convert("RGB"))
    drawn = len(figures.gif_frames(len(episode.trajectory), 12))
    assert 1 < n <= drawn + 5                                      # hold frames may merge
    assert np.abs(first.astype(int) - last.astype(int)).sum() > 0  # the robot moved


def test_episode_gif_needs_truths(scenario, episode, tmp_path):
    with pytest.raises(ValueError, match="keep_truth"):
        figures.episode_gif(scenario, dataclasses.replace(episode, truths=[]), tmp_path / "x.gif")
    with pytest.raises(ValueError):
        figures.episode_gif(scenario, episode, tmp_path / "x.gif", stride=0)
    assert plt.get_fignums() == []


# --------------------------------------------------------------------------- knowledge
@pytest.fixture(scope="module")
def kepisode(scenario):
    return run_episode(scenario, keep_truth=True, keep_perception=True)


def _legend_labels(ax):
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg is not None else []


def test_keep_perception_keeps_one_scan_and_list_per_step(scenario, episode, kepisode):
    assert episode.scans == [] and episode.obstacle_lists == []          # off by default
    assert len(kepisode.scans) == len(kepisode.obstacle_lists) == len(kepisode.trajectory) - 1
    assert kepisode.trajectory == episode.trajectory                    # keeping changes nothing
    assert kepisode.scans[-1] is not None and kepisode.obstacle_lists[-1] is not None


def _tracks(k_scan):
    """An obstacle list of each kind the tracker reports: static, moving, tentative, and
    static returns (length unit of the scan)."""
    from shared import messages as msg

    return msg.ObstacleList(stamp=k_scan.stamp, unit=k_scan.unit, static_points=[[13.0, 9.5], [15.5, 12.0]],
                            obstacles=[msg.TrackedObstacle(id=1, x=13.0, y=12.0, radius=2.5),
                                       msg.TrackedObstacle(id=2, x=18.0, y=14.0, vx=2.0, vy=-1.0,
                                                           radius=1.5, motion="moving",
                                                           pos_cov=[0.2, 0.0, 0.0, 0.1]),
                                       msg.TrackedObstacle(id=3, x=8.0, y=20.0, radius=1.0,
                                                           confirmed=False)])


def test_knowledge_panel_draws_scan_and_tracks_with_arrows(scenario, kepisode):
    from matplotlib.patches import Circle, Ellipse, FancyArrow

    k = len(kepisode.scans) // 2
    scan, ol = kepisode.scans[k], _tracks(kepisode.scans[k])
    fig, ax = plt.subplots()
    try:
        xy = [(x, y) for _, x, y in kepisode.trajectory[: k + 1]]
        figures.draw_knowledge(ax, kepisode.truths[k], scan, ol, xy, scenario.bounds, scenario.units)
        labels = _legend_labels(ax)
        for want in ("laser returns", "sensor range", "static track", "moving track",
                     "tentative track", "static returns (tracker)", "robot", "target", "path"):
            assert want in labels, (want, labels)
        assert any(lab.startswith("tracked velocity") for lab in labels)
        arrows = [a for a in ax.patches if isinstance(a, FancyArrow)]
        assert len(arrows) == 1                                          # the moving track only
        assert sum(type(a) is Ellipse for a in ax.patches) == 1       # its 2-sigma ellipse
        assert not any(lab.endswith("(truth)") for lab in labels)        # no true obstacles
        returns = [ln for ln in ax.lines if ln.get_marker() == "."]
        assert returns and len(returns[0].get_xdata()) > 0
        centres = {tuple(np.round(c.center, 6)) for c in ax.patches if isinstance(c, Circle)}
        assert {(13.0, 12.0), (18.0, 14.0), (8.0, 20.0)} <= centres
        assert ax.get_xlabel() == f"x ({scenario.units})"
    finally:
        plt.close(fig)


def test_knowledge_panel_before_any_track(scenario, kepisode):
    fig, ax = plt.subplots()
    try:
        figures.draw_knowledge(ax, kepisode.truths[0], None, None, [], scenario.bounds, scenario.units)
        assert "no tracks yet" in ax.get_title()
        assert "laser returns" not in _legend_labels(ax) and "robot" in _legend_labels(ax)
    finally:
        plt.close(fig)


def test_episode_gif_with_knowledge_has_two_panels(scenario, kepisode, tmp_path, captured):
    out = figures.episode_gif(scenario, kepisode, tmp_path / "k.gif", fps=2, stride=40,
                              knowledge=True)
    with Image.open(out) as im:
        assert im.size[0] == 2 * figures.GIF_WIDTH_PX and im.n_frames > 1
    fig = captured[-1]
    truth_ax, know_ax = fig.axes[:2]
    assert "static obstacle" in _legend_labels(truth_ax) and "goal tolerance" in _legend_labels(truth_ax)
    assert "laser returns" in _legend_labels(know_ax)
    assert f"{kepisode.scenario}: {kepisode.planner}, seed {kepisode.seed}" in fig._suptitle.get_text()


def test_episode_gif_knowledge_needs_perception(scenario, episode, tmp_path):
    with pytest.raises(ValueError, match="keep_perception"):
        figures.episode_gif(scenario, episode, tmp_path / "x.gif", knowledge=True)
    assert plt.get_fignums() == []
