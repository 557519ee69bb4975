"""Evaluation figures (matplotlib, Agg): one episode's trajectory, a planner comparison
over many runs, and an animated GIF of one episode.

    from services.compose import run_episode
    from services.evaluation.figures import trajectory_figure, comparison_figure, episode_gif
    ep = run_episode(sc, seed=1, keep_truth=True)
    trajectory_figure(sc, ep, "out/static30-goa-1.png")
    episode_gif(sc, ep, "out/static30-goa-1.gif")
    comparison_figure(rows, "out/comparison.png", paper={"goa": {"path_length": 144.34,
                                                                 "arrival_time": 32.02}})

Lengths are in the scenario's unit (``scenario.units``, cm in the paper's scenarios),
times in simulation seconds (step ``seq`` is at ``seq * scenario.dt`` s). Every function
returns the Path it wrote, creates the parent folders and closes its figures. What the
figures show and how to read them: docs/figures.md.

Artists carry a ``gid`` so that tests and callers can find them: ``bounds``,
``robot-path`` (LineCollection, colour = time in s), ``start``, ``target``,
``target-start`` / ``target-trace`` (moving target), ``takeover``, ``blocked``,
``robot-final``, ``obstacle-<id>`` (patch), ``trace-<id>`` / ``arrow-<id>`` (moving
obstacles only); in the comparison figure ``box-<planner>``, ``paper``,
``no-successes-<planner>``, ``success-<planner>`` (bar) and ``rate-<planner>`` (label).
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import patches, transforms  # noqa: E402
from matplotlib.animation import PillowWriter  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import Normalize  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from services.viewer.draw import _rect  # noqa: E402  (rotated-rectangle patch helper)
from shared import messages as m  # noqa: E402
from shared.scenario import Scenario  # noqa: E402

# Command statuses in which the planner follows the straight line or stands by: every
# other status (optimised, blocked, and any mode a planner adds) is GOA "taking over".
PASSIVE_STATUSES = frozenset({"straight", "arrived", "idle", "stale"})
OUTCOMES = ("success", "collision", "timeout", "blocked")
OUTCOME_COLOURS = {"success": "tab:green", "collision": "tab:red", "timeout": "tab:orange",
                   "blocked": "0.55", "other": "tab:purple"}
STATIC_STYLE = dict(fc="0.45", ec="0.15", lw=0.8)            # static obstacles: grey
MOVING_STYLE = dict(fc="tab:orange", ec="saddlebrown", lw=1.0)  # moving obstacles: orange
TRACE_COLOUR = "saddlebrown"
PATH_CMAP = "viridis"
GIF_WIDTH_PX = 480
GIF_MAX_FRAMES = 100
GIF_HOLD_S = 1.0        # the last frame is held this long, s
PROGRESS_MIN_FRAMES = 20  # a tqdm bar from this many frames on


# =========================================================================== helpers
def _prepare(path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


def _initial_world(scenario: Scenario, seed: int) -> tuple[list[m.ObstacleTruth], tuple[float, float]]:
    """Obstacles and target position at t = 0 from the scenario itself (no truths kept)."""
    world = scenario.resolve(seed)
    obs = [m.ObstacleTruth(id=o.id, shape=o.shape, x=float(o.start[0]), y=float(o.start[1]),
                           theta=float(o.theta), radius=float(o.radius), width=float(o.width),
                           height=float(o.height), moving=bool(o.moving))
           for o in world.obstacles]
    return obs, (float(world.target.start[0]), float(world.target.start[1]))


def _obstacle_patch(o: m.ObstacleTruth, style: Mapping[str, Any], **extra: Any) -> patches.Patch:
    """A circle or rotated rectangle at the obstacle's pose (length unit)."""
    if o.shape == "circle":
        p: patches.Patch = patches.Circle((o.x, o.y), o.radius)
    else:
        p = _rect(o.x, o.y, o.width, o.height, o.theta, "none")
    p.set(facecolor=style["fc"], edgecolor=style["ec"], linewidth=style["lw"], alpha=None)
    p.set(**extra)
    return p


def _rect_corner(x: float, y: float, w: float, h: float, theta: float) -> tuple[float, float]:
    """Bottom-left corner (before rotation) of a w x h rectangle centred at (x, y)."""
    c, s = math.cos(theta), math.sin(theta)
    return x - (c * w / 2 - s * h / 2), y - (s * w / 2 + c * h / 2)


def _extent(o: m.ObstacleTruth) -> float:
    """Circumradius of the obstacle, length unit."""
    return o.radius if o.shape == "circle" else 0.5 * math.hypot(o.width, o.height)


def _obstacle_traces(truths: Sequence[m.WorldTruth]) -> dict[int, np.ndarray]:
    """Centre (T, 2) over time of every moving obstacle, by id."""
    traces: dict[int, list[tuple[float, float]]] = {}
    for tr in truths:
        for o in tr.obstacles:
            if o.moving:
                traces.setdefault(o.id, []).append((o.x, o.y))
    return {k: np.asarray(v, float) for k, v in traces.items()}


def _direction(o: m.ObstacleTruth, trace: np.ndarray | None) -> np.ndarray | None:
    """Unit vector of the obstacle's motion at the end: its velocity, else the trace's
    last displacement; None when it does not move."""
    v = np.array([o.vx, o.vy], float)
    if np.hypot(*v) <= 1e-12 and trace is not None and len(trace) > 1:
        d = trace[1:] - trace[:-1]
        moved = np.flatnonzero(np.hypot(d[:, 0], d[:, 1]) > 1e-12)
        v = d[moved[-1]] if moved.size else v
    n = float(np.hypot(*v))
    return v / n if n > 1e-12 else None


def run_starts(statuses: Sequence[str], active: Iterable[str] | None = None) -> list[int]:
    """Indices where a run of statuses counted as active begins. ``active``: the set of
    active statuses (default: everything not in PASSIVE_STATUSES)."""
    act = (lambda s: s not in PASSIVE_STATUSES) if active is None else (lambda s, a=set(active): s in a)
    flags = [act(s) for s in statuses]
    return [i for i, f in enumerate(flags) if f and (i == 0 or not flags[i - 1])]


def _episode_numbers(scenario: Scenario, episode: Any) -> dict[str, Any]:
    """Outcome, path length (length unit), arrival and end time (s) of an episode."""
    xy = np.asarray([(x, y) for _, x, y in episode.trajectory], float).reshape(-1, 2)
    length = float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0
    end = episode.trajectory[-1][0] * scenario.dt if episode.trajectory else 0.0
    if episode.outcome is None:
        return {"outcome": "unfinished", "path_length": length, "arrival_time": None, "time": end}
    res = episode.result
    return {"outcome": res.get("outcome"),
            "path_length": length if res.get("path_length") is None else float(res["path_length"]),
            "arrival_time": res.get("arrival_time"),
            "time": end if res.get("time") is None else float(res["time"])}


def _frame_axes(ax, bounds, units: str) -> None:
    b = bounds
    pad = 0.02 * max(b.xmax - b.xmin, b.ymax - b.ymin)
    ax.add_patch(patches.Rectangle((b.xmin, b.ymin), b.xmax - b.xmin, b.ymax - b.ymin,
                                   fill=False, lw=1.5, ec="black", gid="bounds", zorder=1))
    ax.set_xlim(b.xmin - pad, b.xmax + pad)
    ax.set_ylim(b.ymin - pad, b.ymax + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x ({units})")
    ax.set_ylabel(f"y ({units})")
    ax.grid(True, alpha=0.25, lw=0.5)


# =========================================================================== trajectory
def trajectory_figure(scenario: Scenario, episode: Any, path: str | Path, *,
                      title: str | None = None) -> Path:
    """PNG of one episode in the style of the paper's Figures 5-10.

    Arena, obstacles at their final positions (static grey, moving orange with their
    centre's trace and an arrow along their last direction of motion), the robot's path
    coloured by time (colour bar in s), start (hexagon), target (square; a moving target
    also gets its trace and a hollow square where it started), the points where GOA took
    over (first step of each run of non-straight commands), the robot disc at the end.
    ``title`` replaces the first title line (scenario, planner, seed); the second line
    (outcome, path length, arrival time) is always there. Without ``episode.truths`` the
    scenario's initial obstacles are drawn and the title says so.
    """
    out = _prepare(path)
    units = scenario.units
    dt = scenario.dt
    truths = list(episode.truths)
    if truths:
        final = truths[-1]
        obstacles = list(final.obstacles)
        target_xy = np.asarray([(t.target.x, t.target.y) for t in truths], float)
        tolerance = final.target.tolerance
    else:
        obstacles, tgt0 = _initial_world(scenario, episode.seed)
        target_xy = np.asarray([tgt0], float)
        tolerance = scenario.goal_tolerance
    traces = _obstacle_traces(truths)
    nums = _episode_numbers(scenario, episode)

    fig, ax = plt.subplots(figsize=(7.6, 7.4), dpi=110)
    try:
        _frame_axes(ax, scenario.bounds, units)
        b = scenario.bounds
        size = max(b.xmax - b.xmin, b.ymax - b.ymin)
        # obstacles, their traces and directions
        for o in obstacles:
            style = MOVING_STYLE if o.moving else STATIC_STYLE
            ax.add_patch(_obstacle_patch(o, style, gid=f"obstacle-{o.id}", zorder=3))
            tr = traces.get(o.id)
            if o.moving and tr is not None and len(tr) > 1:
                ax.plot(tr[:, 0], tr[:, 1], "-", color=TRACE_COLOUR, lw=0.8, alpha=0.8,
                        gid=f"trace-{o.id}", zorder=2)
                first = truths[0].obstacles[[q.id for q in truths[0].obstacles].index(o.id)]
                ax.add_patch(_obstacle_patch(first, dict(fc="none", ec=TRACE_COLOUR, lw=0.6),
                                             ls="--", gid=f"obstacle-start-{o.id}", zorder=2))
            u = _direction(o, tr) if o.moving else None
            if u is not None:
                tip = np.array([o.x, o.y]) + u * (_extent(o) + 0.04 * size)
                ax.annotate("", xy=tuple(tip), xytext=(o.x, o.y), gid=f"arrow-{o.id}", zorder=4,
                            arrowprops=dict(arrowstyle="-|>", color="darkred", lw=1.3,
                                            shrinkA=0, shrinkB=0, mutation_scale=12))
        # target (and its trace when it moves)
        moving_target = len(target_xy) > 1 and np.ptp(target_xy, axis=0).max() > 1e-9
        if moving_target:
            ax.plot(target_xy[:, 0], target_xy[:, 1], "-", color="tab:green", lw=1.2, alpha=0.8,
                    gid="target-trace", zorder=4, label="target's trace")
            ax.plot(*target_xy[0], "s", ms=10, mfc="none", mec="darkgreen", mew=1.5,
                    gid="target-start", zorder=6, label="target at t = 0")
        ax.add_patch(patches.Circle(tuple(target_xy[-1]), tolerance, fill=False, ec="darkgreen",
                                    ls=":", lw=0.9, zorder=4, gid="target-tolerance"))
        ax.plot(*target_xy[-1], "s", ms=11, mfc="tab:green", mec="black", mew=1.0,
                gid="target", zorder=7, label="target" + (" (final)" if moving_target else ""))
        # robot path coloured by time
        seqs = np.asarray([s for s, _, _ in episode.trajectory], float)
        xy = np.asarray([(x, y) for _, x, y in episode.trajectory], float).reshape(-1, 2)
        t = seqs * dt                                              # t_k = seq_k * dt, s
        t_end = float(t[-1]) if len(t) else 0.0
        norm = Normalize(vmin=float(t[0]) if len(t) else 0.0, vmax=max(t_end, (t[0] if len(t) else 0.0) + dt))
        segs = np.stack([xy[:-1], xy[1:]], axis=1) if len(xy) > 1 else np.zeros((0, 2, 2))
        lc = LineCollection(segs, cmap=PATH_CMAP, norm=norm, lw=2.2, gid="robot-path", zorder=5,
                            capstyle="round")
        lc.set_array(0.5 * (t[:-1] + t[1:]) if len(t) > 1 else np.zeros(0))  # segment mid-times, s
        ax.add_collection(lc)
        cb = fig.colorbar(lc, ax=ax, fraction=0.046, pad=0.03)
        cb.set_label("time (s)")
        # GOA take-overs and blocked runs, at the robot's position when the command was made
        pos = {int(s): (x, y) for s, x, y in episode.trajectory}
        statuses = [c[3] for c in episode.commands]
        cseq = [int(c[0]) for c in episode.commands]
        who = "GOA" if str(episode.planner).lower().startswith("goa") else str(episode.planner)
        take = [pos[cseq[i]] for i in run_starts(statuses) if cseq[i] in pos]
        if take:
            tk = np.asarray(take)
            ax.plot(tk[:, 0], tk[:, 1], "D", ms=6, mfc="magenta", mec="white", mew=0.8, ls="none",
                    gid="takeover", zorder=8, label=f"{who} takes over ({len(take)}x)")
        blk = [pos[cseq[i]] for i in run_starts(statuses, {"blocked"}) if cseq[i] in pos]
        if blk:
            bk = np.asarray(blk)
            ax.plot(bk[:, 0], bk[:, 1], "X", ms=9, mfc="black", mec="white", mew=0.8, ls="none",
                    gid="blocked", zorder=8, label=f"blocked ({len(blk)}x)")
        # start and robot at the end
        ax.plot(*scenario.robot.start, "h", ms=14, mfc="tab:blue", mec="black", mew=1.0,
                gid="start", zorder=7, label="start")
        end_colour = "red" if nums["outcome"] == "collision" else "navy"
        if len(xy):
            ax.add_patch(patches.Circle(tuple(xy[-1]), scenario.robot.radius, fill=False,
                                        ec=end_colour, lw=1.6, gid="robot-final", zorder=8))
        # legend (proxies for the patches) below the axes
        handles, _ = ax.get_legend_handles_labels()
        proxies = []
        if any(not o.moving for o in obstacles):
            proxies.append(patches.Patch(fc=STATIC_STYLE["fc"], ec=STATIC_STYLE["ec"],
                                         label="static obstacle"))
        if any(o.moving for o in obstacles):
            proxies.append(patches.Patch(fc=MOVING_STYLE["fc"], ec=MOVING_STYLE["ec"],
                                         label="moving obstacle" + (" (final)" if truths else " (t = 0)")))
        if traces:
            proxies += [Line2D([], [], color=TRACE_COLOUR, lw=0.8, label="its centre's trace"),
                        patches.Patch(fc="none", ec=TRACE_COLOUR, ls="--",
                                      label="moving obstacle at t = 0")]
        proxies.append(Line2D([], [], color=end_colour, marker="o", mfc="none", ls="none", ms=8,
                              label="robot at the end" + (" (collision)" if end_colour == "red" else "")))
        ax.legend(handles=proxies + handles, loc="upper center", bbox_to_anchor=(0.5, -0.09),
                  ncol=3, fontsize=8, frameon=False)
        # title
        head = title or f"{episode.scenario}: {episode.planner}, seed {episode.seed}"
        arr = nums["arrival_time"]
        line2 = (f"{nums['outcome']}, path {nums['path_length']:.2f} {units}, "
                 + (f"arrival {arr:.2f} s" if arr is not None
                    else f"no arrival (ended at {nums['time']:.2f} s)"))
        if not truths:
            line2 += "\n(no truths kept: obstacles at their initial positions)"
        ax.set_title(f"{head}\n{line2}", fontsize=10)
        fig.savefig(out, bbox_inches="tight")
    finally:
        plt.close(fig)
    return out


# =========================================================================== comparison
def _finite(values: Iterable[Any]) -> np.ndarray:
    a = np.asarray([v for v in values if v is not None], float)
    return a[np.isfinite(a)]


def _paper_for(paper: Mapping[str, Any] | None, scenario: str, planners: Sequence[str]) -> dict:
    """{planner: {"path_length": x, "arrival_time": y}}: ``paper`` itself, or
    ``paper[scenario]`` when it is keyed by scenario."""
    if not paper:
        return {}
    sub = paper.get(scenario)
    if (scenario not in planners and isinstance(sub, Mapping)
            and all(isinstance(v, Mapping) for v in sub.values())):
        return dict(sub)
    return {k: v for k, v in paper.items() if isinstance(v, Mapping)}


def _box_panel(ax, data: list[np.ndarray], planners: Sequence[str], paper: dict,
               key: str, ylabel: str, runs: Sequence[int]) -> None:
    """Box plot per planner (successful runs), runs as dots, paper numbers as stars;
    ``runs``: number of runs per planner (0: "no runs" instead of "no successes")."""
    x = np.arange(len(planners), dtype=float)
    full = [i for i, d in enumerate(data) if d.size]
    if full:
        bp = ax.boxplot([data[i] for i in full], positions=x[full], widths=0.5, patch_artist=True,
                        showfliers=False, medianprops=dict(color="black", lw=1.5))
        for i, box in zip(full, bp["boxes"]):
            box.set(facecolor="lightsteelblue", edgecolor="steelblue", gid=f"box-{planners[i]}")
        for i in full:
            d = data[i]
            off = 0.3 * (np.arange(d.size) * 0.618034 % 1.0 - 0.5)  # deterministic spread (golden ratio)
            ax.plot(x[i] + off, d, ".", color="steelblue", ms=3, alpha=0.6, zorder=3)
    trans = transforms.blended_transform_factory(ax.transData, ax.transAxes)
    for i, d in enumerate(data):
        if not d.size:
            ax.text(x[i], 0.5, "no successes" if runs[i] else "no runs", transform=trans,
                    ha="center", va="center",
                    rotation=90, fontsize=8, color="0.35", gid=f"no-successes-{planners[i]}")
    px = [(x[i] + 0.36, float(paper[p][key])) for i, p in enumerate(planners)
          if p in paper and paper[p].get(key) is not None]
    if px:
        pa = np.asarray(px)
        ax.plot(pa[:, 0], pa[:, 1], "*", ms=12, color="crimson", mec="black", mew=0.5, ls="none",
                gid="paper", zorder=5, label="paper")
    if not full and not px:
        ax.set_ylim(0.0, 1.0)
    ax.set_ylabel(ylabel)
    ax.grid(True, axis="y", alpha=0.3)


def comparison_figure(rows: list[dict], path: str | Path, *, paper: dict | None = None) -> Path:
    """PNG comparing planners over many runs: per scenario (one row of panels each) path
    length and arrival time over the successful runs (box = quartiles, whiskers 1.5 IQR,
    dots = runs) and the outcome mix (stacked bar: success, collision, timeout, blocked;
    the label on top is the success rate). ``rows``: dicts like episodes.jsonl lines
    (scenario, planner, seed, outcome, path_length, arrival_time, ...). ``paper``:
    {planner: {"path_length": x, "arrival_time": y}} (or that keyed by scenario), drawn as
    red stars beside our boxes. Planners with no success get an empty box and a note.
    """
    rows = list(rows)
    if not rows:
        raise ValueError("comparison_figure: no rows")
    for i, r in enumerate(rows):
        if "planner" not in r or "outcome" not in r:
            raise ValueError(f"comparison_figure: row {i} lacks 'planner' or 'outcome': {r!r}")
    out = _prepare(path)
    scenarios = list(dict.fromkeys(str(r.get("scenario", "")) for r in rows))
    planners = list(dict.fromkeys(str(r["planner"]) for r in rows))
    units = str(rows[0].get("units", "cm"))
    width = max(10.0, 3 * (1.2 + 0.6 * len(planners)))       # inches
    fig, axes = plt.subplots(len(scenarios), 3, figsize=(width, 3.9 * len(scenarios)), dpi=110,
                             squeeze=False)
    try:
        x = np.arange(len(planners), dtype=float)
        for row_axes, scen in zip(axes, scenarios):
            mine = [r for r in rows if str(r.get("scenario", "")) == scen]
            by = {p: [r for r in mine if str(r["planner"]) == p] for p in planners}
            ok = {p: [r for r in by[p] if r["outcome"] == "success"] for p in planners}
            pap = _paper_for(paper, scen, planners)
            n_runs = [len(by[p]) for p in planners]
            ticks = [f"{p}\n{len(ok[p])}/{len(by[p])} ok" for p in planners]
            a_len, a_time, a_rate = row_axes
            _box_panel(a_len, [_finite(r.get("path_length") for r in ok[p]) for p in planners],
                       planners, pap, "path_length", f"path length ({units})", n_runs)
            straight = _finite(r.get("straight_distance") for r in mine)
            if straight.size:
                a_len.axhline(float(np.median(straight)), ls=":", color="0.3", lw=1.0,
                              label="straight line", gid="straight")
            _box_panel(a_time, [_finite(r.get("arrival_time") for r in ok[p]) for p in planners],
                       planners, pap, "arrival_time", "arrival time (s)", n_runs)
            a_len.set_title((f"{scen}: " if scen else "") + "path length (successful runs)", fontsize=10)
            a_time.set_title("arrival time (successful runs)", fontsize=10)
            # outcome mix
            bottom = np.zeros(len(planners))
            n = np.array([max(len(by[p]), 1) for p in planners], float)
            kind_of = (lambda r: r["outcome"] if r["outcome"] in OUTCOMES else "other")
            kinds = list(OUTCOMES) + (["other"] if any(kind_of(r) == "other" for r in mine) else [])
            for kind in kinds:
                cnt = np.array([sum(kind_of(r) == kind for r in by[p]) for p in planners], float)
                frac = cnt / n
                bars = a_rate.bar(x, frac, 0.6, bottom=bottom, color=OUTCOME_COLOURS[kind],
                                  edgecolor="white", lw=0.5, label=kind)
                if kind == "success":
                    for p, b in zip(planners, bars):
                        b.set_gid(f"success-{p}")
                bottom += frac
            for i, p in enumerate(planners):
                rate = len(ok[p]) / len(by[p]) if by[p] else 0.0
                a_rate.text(x[i], 1.02, f"{100 * rate:.0f} %" if by[p] else "no runs",
                            ha="center", va="bottom", fontsize=9,
                            fontweight="bold", gid=f"rate-{p}")
            a_rate.set_ylim(0.0, 1.32)
            a_rate.set_yticks(np.linspace(0, 1, 6))
            a_rate.set_ylabel("fraction of runs")
            a_rate.set_title("outcomes (label: success rate)", fontsize=10)
            a_rate.legend(loc="upper center", ncol=len(kinds), fontsize=7, frameon=False,
                          bbox_to_anchor=(0.5, 1.0), handlelength=1.0, columnspacing=0.8)
            for ax in row_axes:
                ax.set_xticks(x, ticks, fontsize=8, rotation=30 if len(planners) > 5 else 0)
                ax.set_xlim(-0.6, len(planners) - 0.4)
            for ax in (a_len, a_time):
                h = [patches.Patch(fc="lightsteelblue", ec="steelblue", label="ours (quartiles)")]
                h += ax.get_legend_handles_labels()[0]
                ax.legend(handles=h, fontsize=7, loc="best")
        fig.tight_layout()
        fig.savefig(out)
    finally:
        plt.close(fig)
    return out


# =========================================================================== GIF
def gif_frames(n_points: int, stride: int, max_frames: int = GIF_MAX_FRAMES) -> list[int]:
    """Trajectory indices drawn: every ``stride``-th point (stride raised so that at most
    ``max_frames`` frames are drawn), the last one always included."""
    if n_points <= 0:
        return []
    stride = max(int(stride), math.ceil(n_points / max(max_frames - 1, 1)))
    idx = list(range(0, n_points, stride))
    if idx[-1] != n_points - 1:
        idx.append(n_points - 1)
    return idx


def _truth_legend(ax, truths: Sequence[m.WorldTruth], radius: float) -> None:
    """The legend of the GIF's truth panel (every mark it draws), below the axes."""
    obs = truths[0].obstacles
    h: list[Any] = []
    if any(not o.moving for o in obs):
        h.append(patches.Patch(fc=STATIC_STYLE["fc"], ec=STATIC_STYLE["ec"], label="static obstacle"))
    if any(o.moving for o in obs):
        h.append(patches.Patch(fc=MOVING_STYLE["fc"], ec=MOVING_STYLE["ec"], label="moving obstacle"))
    h += [patches.Patch(fc="tab:blue", ec="navy", label=f"robot (radius {radius:g})"),
          Line2D([], [], color="tab:blue", lw=1.5, label="path so far"),
          Line2D([], [], marker="h", ls="none", ms=8, mfc="tab:blue", mec="black", label="start"),
          Line2D([], [], marker="s", ls="none", ms=7, mfc="tab:green", mec="black", label="target"),
          patches.Patch(fill=False, ec="darkgreen", ls=":", label="goal tolerance")]
    ax.legend(handles=h, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=7,
              frameon=False)


def draw_knowledge(ax, truth: m.WorldTruth, scan: m.LaserScan | None,
                   obstacles: m.ObstacleList | None, trail: Sequence[tuple[float, float]],
                   bounds, units: str) -> None:
    """What the robot knew at one step, on ``ax`` (cleared): its own disc, path and target
    (odometry and target messages), the latest laser returns and the tracker's obstacle
    list (tracks coloured static/moving/tentative with velocity arrows and 2-sigma
    ellipses, the static returns), drawn by services.viewer.draw so that the GIF and the
    snapshot share one legend; the true obstacles are left out."""
    from services.viewer.draw import draw_world

    ax.clear()
    draw_world(ax, truth=truth.model_copy(update={"obstacles": []}), scan=scan,
               obstacles=obstacles, trail=trail)
    leg = ax.get_legend()
    if leg is not None:                        # the same entries, below the axes
        handles, labels = leg.legend_handles, [t.get_text() for t in leg.get_texts()]
        leg.remove()
        ax.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2,
                  fontsize=7, frameon=False)
    _frame_axes(ax, bounds, units)
    ax.xaxis.label.set_fontsize(8)
    ax.yaxis.label.set_fontsize(8)
    ax.tick_params(labelsize=7)
    ax.set_title("what the robot knew: scan and tracks" + ("" if obstacles is not None
                                                            else " (no tracks yet)"), fontsize=8)


def episode_gif(scenario: Scenario, episode: Any, path: str | Path, *, fps: int = 10,
                stride: int = 2, knowledge: bool = False) -> Path:
    """Animated GIF (480 px wide per panel) of an episode: obstacles moving, the robot
    disc, its path so far, the target, with a legend. Every ``stride``-th step is drawn
    (raised automatically to keep at most ~100 frames); the last frame is held for about
    1 s. Needs ``run_episode(..., keep_truth=True)``; ``knowledge``: a second panel with
    what the robot knew at each frame (:func:`draw_knowledge`), which needs
    ``run_episode(..., keep_perception=True)`` too."""
    from tqdm import tqdm

    if int(fps) < 1 or int(stride) < 1:
        raise ValueError(f"episode_gif: fps and stride must be >= 1 (got fps={fps}, stride={stride})")
    truths = list(episode.truths)
    if not truths:
        raise ValueError("episode_gif: the episode has no world truths; run it with "
                         "run_episode(..., keep_truth=True)")
    if not episode.trajectory:
        raise ValueError("episode_gif: the episode has no trajectory")
    scans = list(getattr(episode, "scans", []))
    lists = list(getattr(episode, "obstacle_lists", []))
    if knowledge and not (scans and lists):
        raise ValueError("episode_gif: knowledge=True needs the episode's scans and obstacle "
                         "lists; run it with run_episode(..., keep_perception=True)")
    out = _prepare(path)
    xy = np.asarray([(x, y) for _, x, y in episode.trajectory], float)
    seqs = [s for s, _, _ in episode.trajectory]
    frames = gif_frames(len(xy), stride, GIF_MAX_FRAMES)
    frames += [frames[-1]] * max(0, int(round(GIF_HOLD_S * fps)) - 1)
    nums = _episode_numbers(scenario, episode)
    units = scenario.units
    drive = getattr(scenario.robot, "drive", "holonomic")

    w = GIF_WIDTH_PX / 100
    if knowledge:
        fig, (ax, kax) = plt.subplots(1, 2, figsize=(2 * w, 1.45 * w), dpi=100)
        fig.subplots_adjust(left=0.06, right=0.99, bottom=0.3, top=0.88, wspace=0.18)
    else:
        fig, ax = plt.subplots(figsize=(w, 1.4 * w), dpi=100)
        fig.subplots_adjust(left=0.11, right=0.98, bottom=0.3, top=0.9)
        kax = None
    try:
        _frame_axes(ax, scenario.bounds, units)
        for a in (ax, kax):
            if a is not None:
                a.tick_params(labelsize=7)
        ax.xaxis.label.set_fontsize(8)
        ax.yaxis.label.set_fontsize(8)
        first = truths[0]
        moving: dict[int, patches.Patch] = {}
        for o in first.obstacles:
            if o.moving:
                moving[o.id] = ax.add_patch(_obstacle_patch(o, MOVING_STYLE, zorder=3))
            else:
                ax.add_patch(_obstacle_patch(o, STATIC_STYLE, zorder=3))
        ax.plot(*scenario.robot.start, "h", ms=10, mfc="tab:blue", mec="black", zorder=6)
        (trail,) = ax.plot([], [], "-", color="tab:blue", lw=1.5, zorder=5)
        tgt_tol = ax.add_patch(patches.Circle((first.target.x, first.target.y), first.target.tolerance,
                                              fill=False, ec="darkgreen", ls=":", lw=0.8, zorder=4))
        (tgt,) = ax.plot([first.target.x], [first.target.y], "s", ms=9, mfc="tab:green", mec="black",
                         zorder=6)
        robot = ax.add_patch(patches.Circle((xy[0, 0], xy[0, 1]), scenario.robot.radius, fc="tab:blue",
                                            ec="navy", zorder=7))
        _truth_legend(ax, truths, scenario.robot.radius)
        if kax is not None:
            ax.set_title("truth (the world)", fontsize=8)
            head = fig.suptitle("", fontsize=9)
        else:
            head = ax.set_title("", fontsize=9)

        def draw(k: int):
            tr = truths[min(k, len(truths) - 1)]
            for o in tr.obstacles:
                p = moving.get(o.id)
                if p is None:
                    continue
                if isinstance(p, patches.Circle):
                    p.set_center((o.x, o.y))
                else:
                    p.set_xy(_rect_corner(o.x, o.y, o.width, o.height, o.theta))
                    p.set_angle(math.degrees(o.theta))
            trail.set_data(xy[: k + 1, 0], xy[: k + 1, 1])
            robot.set_center((xy[k, 0], xy[k, 1]))
            tgt.set_data([tr.target.x], [tr.target.y])
            tgt_tol.set_center((tr.target.x, tr.target.y))
            state = nums["outcome"] if k == len(xy) - 1 else "running"
            head.set_text(f"{episode.scenario}: {episode.planner}, seed {episode.seed}"
                          + (f" ({drive} robot)" if drive != "holonomic" else "")
                          + f"\nt = {seqs[k] * scenario.dt:.1f} s, {state}")
            if kax is not None:
                j = min(k, len(scans) - 1)
                draw_knowledge(kax, tr, scans[j], lists[j], xy[: k + 1], scenario.bounds, units)

        # PillowWriter driven frame by frame (FuncAnimation.save would draw each frame twice)
        writer = PillowWriter(fps=int(fps))
        with tqdm(total=len(frames), desc=f"gif {out.name}", unit="frame", leave=False,
                  disable=len(frames) < PROGRESS_MIN_FRAMES) as bar, writer.saving(fig, str(out), dpi=100):
            for k in frames:
                draw(k)
                writer.grab_frame()
                bar.update(1)
    finally:
        plt.close(fig)
    return out
