"""Pictures of the world (matplotlib, Agg): obstacles, robot, target, scan, tracks, trail.

Pure drawing functions over messages; used by ``goanav snapshot`` and the picture the
launcher writes at the end of a run. Every colour and mark is in the legend, the axes say
the length unit, and every size drawn (marks, arrows, margins) is relative to the robot's
radius, so a scene in cm and the same scene in m look alike.

Truth (what the world really holds) is drawn filled; what the robot knew (scan, tracks,
static returns, the planner's candidates) is drawn as outlines and dots on top.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import patches  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from shared import messages as m  # noqa: E402

STYLE = {
    "static truth": dict(color="dimgray", alpha=0.8),
    "moving truth": dict(color="tab:orange", alpha=0.8),
    "robot": dict(color="tab:blue"),
    "target": dict(color="tab:green"),
    "static track": "purple",
    "moving track": "magenta",
    "tentative track": "violet",
    "scan": "tab:red",
    "static return": "black",
}
VELOCITY_ARROW_S = 1.0   # a velocity arrow shows where the thing is in this many seconds


def scan_points(scan: m.LaserScan) -> np.ndarray:
    """World-frame (P, 2) end points of the valid returns of ``scan``."""
    r = np.asarray(scan.ranges, float)
    a = scan.angle_min + scan.angle_increment * np.arange(len(r)) + scan.pose.theta
    ok = np.isfinite(r) & (r > 0) & (r >= scan.range_min) & (r <= scan.range_max)
    return np.column_stack([scan.pose.x + r[ok] * np.cos(a[ok]), scan.pose.y + r[ok] * np.sin(a[ok])])


def _scale(truth: m.WorldTruth | None, scan: m.LaserScan | None,
           obstacles: m.ObstacleList | None) -> tuple[float, str]:
    """(robot radius, unit) of the scene: the size every mark is drawn relative to."""
    if truth is not None:
        return truth.robot.radius, truth.unit
    unit = scan.unit if scan is not None else (obstacles.unit if obstacles is not None else "m")
    if scan is not None:
        return max(scan.range_max / 50.0, 1e-9), unit
    return 1.0, unit


def _arrow(ax, x: float, y: float, vx: float, vy: float, R: float, colour: str) -> None:
    dx, dy = vx * VELOCITY_ARROW_S, vy * VELOCITY_ARROW_S
    if math.hypot(dx, dy) > 1e-9 * R:
        ax.arrow(x, y, dx, dy, width=0.08 * R, head_width=0.4 * R, head_length=0.4 * R,
                 color=colour, length_includes_head=True, zorder=6)


def _covariance_ellipse(o: m.TrackedObstacle, colour: str, k: float = 2.0) -> patches.Ellipse | None:
    P = np.asarray(o.pos_cov, float).reshape(2, 2)
    if not np.all(np.isfinite(P)) or np.trace(P) <= 0.0:
        return None
    w, V = np.linalg.eigh(0.5 * (P + P.T))
    w = np.clip(w, 0.0, None)
    angle = math.degrees(math.atan2(V[1, 1], V[0, 1]))
    return patches.Ellipse((o.x, o.y), 2 * k * math.sqrt(w[1]), 2 * k * math.sqrt(w[0]),
                           angle=angle, fill=False, ec=colour, ls=":", lw=0.8)


def draw_world(ax, truth: m.WorldTruth | None = None, scan: m.LaserScan | None = None,
               obstacles: m.ObstacleList | None = None, trail: Sequence[tuple[float, float]] = (),
               debug: m.PlanDebug | None = None, title: str = "") -> None:
    """Draw onto ``ax``; every argument is optional."""
    R, unit = _scale(truth, scan, obstacles)
    legend: dict[str, object] = {}
    if truth is not None:
        b = truth.bounds
        ax.add_patch(patches.Rectangle((b.xmin, b.ymin), b.xmax - b.xmin, b.ymax - b.ymin,
                                       fill=False, lw=1.5, ec="black"))
        legend["arena"] = patches.Patch(fill=False, ec="black", lw=1.5)
        for o in truth.obstacles:
            name = "moving truth" if o.moving else "static truth"
            style = STYLE[name]
            if o.shape == "circle":
                ax.add_patch(patches.Circle((o.x, o.y), o.radius, **style))
            else:
                ax.add_patch(_rect(o.x, o.y, o.width, o.height, o.theta, style["color"]))
            legend[f"obstacle, {name.split()[0]} (truth)"] = patches.Patch(**style)
            if o.moving:
                _arrow(ax, o.x, o.y, o.vx, o.vy, R, "tab:red")
                legend[f"true velocity (x {VELOCITY_ARROW_S:g} s)"] = Line2D([], [], color="tab:red", lw=2)
        r = truth.robot
        ax.add_patch(patches.Circle((r.x, r.y), r.radius, zorder=5, **STYLE["robot"]))
        legend["robot"] = patches.Patch(**STYLE["robot"])
        t = truth.target
        ax.plot(t.x, t.y, "s", ms=7, zorder=5, **STYLE["target"])
        ax.add_patch(patches.Circle((t.x, t.y), t.tolerance, fill=False, ec="tab:green", ls="--"))
        legend["target"] = Line2D([], [], marker="s", ls="", ms=7, **STYLE["target"])
        legend["goal tolerance"] = patches.Patch(fill=False, ec="tab:green", ls="--")
        pad = 1.5 * R
        ax.set_xlim(b.xmin - pad, b.xmax + pad)
        ax.set_ylim(b.ymin - pad, b.ymax + pad)
    if len(trail):
        xy = np.asarray(trail, float)
        ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:blue", lw=1.2)
        ax.plot(xy[0, 0], xy[0, 1], "h", color="tab:blue", ms=10)
        legend["path"] = Line2D([], [], color="tab:blue", lw=1.2)
        legend["start"] = Line2D([], [], marker="h", ls="", color="tab:blue", ms=10)
    if scan is not None:
        pts = scan_points(scan)
        if len(pts):
            ax.plot(pts[:, 0], pts[:, 1], ".", color=STYLE["scan"], ms=2)
            legend["laser returns"] = Line2D([], [], marker=".", ls="", color=STYLE["scan"])
        ax.add_patch(patches.Circle((scan.pose.x, scan.pose.y), scan.range_max, fill=False,
                                    ec=STYLE["scan"], ls=":", lw=0.8))
        legend["sensor range"] = patches.Patch(fill=False, ec=STYLE["scan"], ls=":")
    if obstacles is not None:
        _draw_tracks(ax, obstacles, R, legend)
    if debug is not None and debug.swarm:
        sw = np.asarray(debug.swarm, float)
        ax.plot(sw[:, 0], sw[:, 1], ".", color="gold", ms=2)
        legend[f"{debug.planner or 'planner'} candidates"] = Line2D([], [], marker=".", ls="", color="gold")
        if debug.chosen:
            ax.plot(*debug.chosen, "*", color="black", ms=8, zorder=7)
            legend["chosen next position"] = Line2D([], [], marker="*", ls="", color="black", ms=8)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"y [{unit}]")
    if title:
        ax.set_title(title, fontsize=9)
    if legend:
        ax.legend(list(legend.values()), list(legend.keys()), loc="upper left", fontsize=7,
                  bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _draw_tracks(ax, obstacles: m.ObstacleList, R: float, legend: dict[str, object]) -> None:
    """What the tracker said: outlines by motion, velocity arrows, 2-sigma ellipses, the
    static returns."""
    if obstacles.static_points:
        sp = np.asarray(obstacles.static_points, float)
        ax.plot(sp[:, 0], sp[:, 1], ",", color=STYLE["static return"])
        legend["static returns (tracker)"] = Line2D([], [], marker=".", ms=2, ls="",
                                                    color=STYLE["static return"])
    for o in obstacles.obstacles:
        name = ("tentative track" if not o.confirmed else
                "moving track" if o.motion == "moving" else "static track")
        ec = STYLE[name]
        if o.shape == "box":
            ax.add_patch(_rect(o.x, o.y, o.length, o.width, o.theta, ec, fill=False))
        else:
            ax.add_patch(patches.Circle((o.x, o.y), max(o.radius, 0.2 * R), fill=False, ec=ec, lw=1.2))
        legend[name] = patches.Patch(fill=False, ec=ec, lw=1.2)
        ell = _covariance_ellipse(o, ec)
        if ell is not None:
            ax.add_patch(ell)
            legend["track position, 2 sigma"] = patches.Patch(fill=False, ec="gray", ls=":")
        if o.motion == "moving":
            _arrow(ax, o.x, o.y, o.vx, o.vy, R, ec)
            legend[f"tracked velocity (x {VELOCITY_ARROW_S:g} s)"] = Line2D([], [], color=ec, lw=2)


def _rect(x: float, y: float, w: float, h: float, theta: float, colour: str, fill: bool = True):
    # bottom-left corner of a w x h rectangle centred at (x, y), rotated by theta
    c, s = math.cos(theta), math.sin(theta)
    bx = x - (c * w / 2 - s * h / 2)
    by = y - (s * w / 2 + c * h / 2)
    kw = dict(color=colour, alpha=0.8) if fill else dict(fill=False, ec=colour, lw=1.2)
    return patches.Rectangle((bx, by), w, h, angle=math.degrees(theta), **kw)


def save_picture(path: str | Path, **kwargs) -> Path:
    """Draw with :func:`draw_world` into a PNG at ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(9.5, 7), dpi=110)
    try:
        draw_world(ax, **kwargs)
        fig.tight_layout()
        fig.savefig(path)
    finally:
        plt.close(fig)
    return path
