"""Occupancy grids for the grid planners (dstar-lite): a regular grid over the operating
area and the numpy rasterisation of tracked obstacles (circles, rotated boxes) inflated by
the robot radius + safety margin.

Cells are indexed (i, j) along (x, y); flat index ``k = i * ny + j``. Cell (i, j) has its
centre at (x0 + (i + 0.5) cell, y0 + (j + 0.5) cell). Lengths in the scenario's unit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SNAP = 1e-9   # a coordinate within 1e-9 cells of a cell edge counts as on it: the same cell
              # in any length unit (0.2 m / 0.01 m is 20.000000000000004, 20 cm / 1 cm is 20)


def cell_index(u: np.ndarray | float) -> np.ndarray | int:
    """floor(u) of a coordinate in cells, snapped to the nearer edge within SNAP."""
    if isinstance(u, np.ndarray):
        return np.floor(u + SNAP).astype(int)
    return int(math.floor(u + SNAP))


def cell_count(u: float) -> int:
    """ceil(u) of an extent in cells, snapped within SNAP."""
    return int(math.ceil(u - SNAP))


@dataclass(frozen=True)
class Grid:
    """A regular grid: origin (x0, y0) (lower-left corner), cell size, nx x ny cells."""

    x0: float
    y0: float
    cell: float
    nx: int
    ny: int

    @classmethod
    def covering(cls, xmin: float, xmax: float, ymin: float, ymax: float, cell: float,
                 max_cells: int = 1_000_000) -> "Grid":
        """The grid of ``cell`` size covering the box (cells coarsened if more than
        ``max_cells`` would be needed)."""
        w, h = max(xmax - xmin, cell), max(ymax - ymin, cell)
        while cell_count(w / cell) * cell_count(h / cell) > max_cells:
            cell *= 2.0
        return cls(float(xmin), float(ymin), float(cell), cell_count(w / cell),
                   cell_count(h / cell))

    @property
    def size(self) -> int:
        return self.nx * self.ny

    def centres(self) -> np.ndarray:
        """(nx * ny, 2) cell centres in flat order."""
        i, j = np.meshgrid(np.arange(self.nx), np.arange(self.ny), indexing="ij")
        return np.stack([self.x0 + (i.ravel() + 0.5) * self.cell,
                         self.y0 + (j.ravel() + 0.5) * self.cell], axis=1)

    def cell_of(self, p: np.ndarray) -> int:
        """Flat index of the cell holding point p (clamped into the grid)."""
        i = min(max(cell_index((p[0] - self.x0) / self.cell), 0), self.nx - 1)
        j = min(max(cell_index((p[1] - self.y0) / self.cell), 0), self.ny - 1)
        return i * self.ny + j

    def centre(self, k: int) -> np.ndarray:
        i, j = divmod(k, self.ny)
        return np.array([self.x0 + (i + 0.5) * self.cell, self.y0 + (j + 0.5) * self.cell])

    def centres_of(self, ks: np.ndarray) -> np.ndarray:
        ks = np.asarray(ks, int)
        i, j = ks // self.ny, ks % self.ny
        return np.stack([self.x0 + (i + 0.5) * self.cell, self.y0 + (j + 0.5) * self.cell], axis=1)


def _own_sdf(pts: np.ndarray, kind: np.ndarray, c: np.ndarray, r: np.ndarray,
             h: np.ndarray, th: np.ndarray) -> np.ndarray:
    """Signed distance (M, P) from each shape m's own points pts (M, P, 2): circles
    (kind 0: |p - c| - r) and rotated boxes (kind 1, half extents h, rotation th)."""
    d = pts - c[:, None, :]
    circ = np.hypot(d[..., 0], d[..., 1]) - r[:, None]
    cos, sin = np.cos(th)[:, None], np.sin(th)[:, None]
    lx = np.abs(cos * d[..., 0] + sin * d[..., 1]) - h[:, None, 0]      # R(-theta) (p - c)
    ly = np.abs(-sin * d[..., 0] + cos * d[..., 1]) - h[:, None, 1]
    box = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0)) + np.minimum(np.maximum(lx, ly), 0.0)
    return np.where(kind[:, None] == 0, circ, box)


def rasterise(grid: Grid, cc: np.ndarray, cr: np.ndarray, bc: np.ndarray, bh: np.ndarray,
              bt: np.ndarray, inflate: float) -> np.ndarray:
    """Occupancy (nx * ny,) bool: cells whose centre is within ``inflate`` of a circle
    (centres cc (C, 2), radii cr (C,)) or a box (centres bc (B, 2), half extents bh (B, 2),
    rotations bt (B,)). One numpy expression over every shape and the cells of a square
    patch around it (the patch of the largest shape)."""
    occ = np.zeros(grid.size, bool)
    C, B = len(cr), len(bt)
    if C + B == 0:
        return occ
    c = np.concatenate([np.asarray(cc, float).reshape(-1, 2), np.asarray(bc, float).reshape(-1, 2)])
    r = np.concatenate([np.asarray(cr, float), np.zeros(B)])
    h = np.concatenate([np.zeros((C, 2)), np.asarray(bh, float).reshape(-1, 2)])
    th = np.concatenate([np.zeros(C), np.asarray(bt, float)])
    kind = np.concatenate([np.zeros(C, int), np.ones(B, int)])
    reach = np.maximum(r, np.hypot(h[:, 0], h[:, 1])) + inflate       # bounding radius
    half = int(math.ceil(float(reach.max()) / grid.cell)) + 1          # patch half width, cells
    off = np.arange(-half, half + 1)
    oi, oj = np.meshgrid(off, off, indexing="ij")
    ci = cell_index((c[:, 0] - grid.x0) / grid.cell)
    cj = cell_index((c[:, 1] - grid.y0) / grid.cell)
    I = ci[:, None] + oi.ravel()[None]                                # (M, P) cell indices
    J = cj[:, None] + oj.ravel()[None]
    inside = (I >= 0) & (I < grid.nx) & (J >= 0) & (J < grid.ny)
    pts = np.stack([grid.x0 + (I + 0.5) * grid.cell, grid.y0 + (J + 0.5) * grid.cell], axis=-1)
    hit = inside & (_own_sdf(pts, kind, c, r, h, th) <= inflate)
    occ[(I * grid.ny + J)[hit]] = True
    return occ


def walls(grid: Grid, xmin: float, xmax: float, ymin: float, ymax: float,
          inflate: float) -> np.ndarray:
    """Cells (nx * ny,) bool whose centre is within ``inflate`` of the walls of the box
    [xmin, xmax] x [ymin, ymax] or outside it."""
    p = grid.centres()
    d = np.minimum.reduce([p[:, 0] - xmin, xmax - p[:, 0], p[:, 1] - ymin, ymax - p[:, 1]])
    return d <= inflate


def line_free(grid: Grid, occ: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """True when every cell sampled along the segment a-b (spacing cell / 2) is free."""
    n = max(2, int(math.ceil(float(np.hypot(*(b - a))) / (0.5 * grid.cell))) + 1)
    s = np.linspace(0.0, 1.0, n)[:, None]
    q = a[None] + s * (b - a)[None]
    i = np.clip(cell_index((q[:, 0] - grid.x0) / grid.cell), 0, grid.nx - 1)
    j = np.clip(cell_index((q[:, 1] - grid.y0) / grid.cell), 0, grid.ny - 1)
    return not bool(occ[i * grid.ny + j].any())
