"""Pictures of the world (matplotlib, Agg): obstacles, robot, target, scan, tracks, trail.

Pure drawing functions over messages; used by ``goanav snapshot`` and the picture the
launcher writes at the end of a run.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Iterable, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import patches  # noqa: E402

from shared import messages as m  # noqa: E402


def scan_points(scan: m.LaserScan) -> np.ndarray:
    """World-frame (P, 2) end points of the valid returns of ``scan``."""
    r = np.asarray(scan.ranges, float)
    a = scan.angle_min + scan.angle_increment * np.arange(len(r)) + scan.pose.theta
    ok = np.isfinite(r) & (r > 0) & (r >= scan.range_min) & (r <= scan.range_max)
    return np.column_stack([scan.pose.x + r[ok] * np.cos(a[ok]), scan.pose.y + r[ok] * np.sin(a[ok])])


def draw_world(ax, truth: m.WorldTruth | None = None, scan: m.LaserScan | None = None,
               obstacles: m.ObstacleList | None = None, trail: Sequence[tuple[float, float]] = (),
               debug: m.PlanDebug | None = None, title: str = "") -> None:
    """Draw onto ``ax``; every argument is optional."""
    if truth is not None:
        b = truth.bounds
        ax.add_patch(patches.Rectangle((b.xmin, b.ymin), b.xmax - b.xmin, b.ymax - b.ymin,
                                       fill=False, lw=1.5, ec="black"))
        for o in truth.obstacles:
            colour = "tab:orange" if o.moving else "dimgray"
            if o.shape == "circle":
                ax.add_patch(patches.Circle((o.x, o.y), o.radius, color=colour, alpha=0.8))
            else:
                ax.add_patch(_rect(o.x, o.y, o.width, o.height, o.theta, colour))
            if o.moving and (o.vx or o.vy):
                ax.arrow(o.x, o.y, o.vx, o.vy, width=0.15, color="tab:red", length_includes_head=True)
        r = truth.robot
        ax.add_patch(patches.Circle((r.x, r.y), r.radius, color="tab:blue", zorder=5))
        t = truth.target
        ax.add_patch(patches.Rectangle((t.x - 1.5, t.y - 1.5), 3, 3, color="tab:green", zorder=5))
        ax.add_patch(patches.Circle((t.x, t.y), t.tolerance, fill=False, ec="tab:green", ls="--"))
        ax.set_xlim(b.xmin - 2, b.xmax + 2)
        ax.set_ylim(b.ymin - 2, b.ymax + 2)
    if trail:
        xy = np.asarray(trail, float)
        ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:blue", lw=1.2, label="path")
        ax.plot(xy[0, 0], xy[0, 1], "h", color="tab:blue", ms=10, label="start")
    if scan is not None:
        pts = scan_points(scan)
        if len(pts):
            ax.plot(pts[:, 0], pts[:, 1], ".", color="tab:red", ms=2, label="scan")
        ax.add_patch(patches.Circle((scan.pose.x, scan.pose.y), scan.range_max, fill=False,
                                    ec="tab:red", ls=":", lw=0.8))
    if obstacles is not None:
        for o in obstacles.obstacles:
            ec = "magenta" if o.motion == "moving" else "purple"
            if o.shape == "box":
                ax.add_patch(_rect(o.x, o.y, o.length, o.width, o.theta, ec, fill=False))
            else:
                ax.add_patch(patches.Circle((o.x, o.y), max(o.radius, 0.3), fill=False, ec=ec, lw=1.2))
            if o.motion == "moving":
                ax.arrow(o.x, o.y, o.vx, o.vy, width=0.1, color=ec, length_includes_head=True)
    if debug is not None and debug.swarm:
        sw = np.asarray(debug.swarm, float)
        ax.plot(sw[:, 0], sw[:, 1], ".", color="gold", ms=2, label="grasshoppers")
        if debug.chosen:
            ax.plot(*debug.chosen, "*", color="black", ms=8, label="chosen")
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    if title:
        ax.set_title(title)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(loc="upper left", fontsize=7)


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
    fig, ax = plt.subplots(figsize=(7, 7), dpi=110)
    try:
        draw_world(ax, **kwargs)
        fig.tight_layout()
        fig.savefig(path)
    finally:
        plt.close(fig)
    return path
