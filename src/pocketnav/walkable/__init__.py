"""Walkable space: where a pedestrian can be, per floor, and where floors connect.

A :class:`WalkableSpace` is an occupancy raster per floor (1 = walkable) on one grid shared by
the floors, the connectors between floors (stairs, lifts: a disc and the two floors it joins) and,
when it came from a plan, the plan's wall segments (for counting crossings exactly). It is built

- from a floor plan (:func:`from_plan`): the cells inside the outline and farther than
  ``clear_m`` from every wall (:func:`pocketnav.walkable.plan.read_plan` reads a plan file of line
  segments or a raster with a scale and tie points: ``docs/map_aware.md``);
- from survey walks when there is no plan (:func:`pocketnav.walkable.survey.from_corridors`): the
  union of the walked reference paths widened by a learnt width.

Leak-proof walls: with the default ``clear_m`` = one cell and the step test of the particle filter
(samples every quarter cell along a step, :mod:`pocketnav.fusion._pf_kernels`), a straight step
that crosses a plan wall always meets a blocked cell (the blocked band holds every point within
0.29 cell of the wall, which a crossing step spends at least 0.58 cell in).

Map matching: :meth:`WalkableSpace.match` moves each position of a track that is not walkable, or
that the previous matched position cannot reach without crossing a wall, to the nearest walkable
and reachable one; :meth:`WalkableSpace.snap` only moves positions outside the walkable cells to
the nearest walkable cell centre.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError

FloatArray = NDArray[np.float64]

CELL_M = 0.2
"""Default raster cell of a plan's walkable space, m."""


@dataclass(frozen=True)
class WalkableSpace:
    """Walkable cells per floor (module docstring).

    Attributes
    ----------
    free : (F, ny, nx) uint8
        1 where walkable; row ``i``, column ``j`` is the cell ``[x0 + j c, x0 + (j + 1) c) x
        [y0 + i c, y0 + (i + 1) c)``.
    origin_m : (x0, y0)
        Lower-left corner of cell (0, 0), m.
    cell_m : float
        Cell size ``c``, m.
    floors : tuple of int
        The floor number of each layer of ``free``.
    connectors : (C, 5) float
        ``x_m, y_m, radius_m, floor_a, floor_b``: a particle may change between ``floor_a`` and
        ``floor_b`` only within ``radius_m`` of ``(x_m, y_m)`` (``inf``: anywhere, for a venue
        whose stairs are unknown).
    walls_m : (W, 5) float
        ``x0, y0, x1, y1, floor`` of the plan's walls (empty for a survey-learnt space).
    source : str
        Where it came from (``plan``, ``plan-raster``, ``survey``).
    """

    free: NDArray[np.uint8]
    origin_m: tuple[float, float]
    cell_m: float
    floors: tuple[int, ...]
    connectors: FloatArray = field(default_factory=lambda: np.zeros((0, 5)))
    walls_m: FloatArray = field(default_factory=lambda: np.zeros((0, 5)))
    source: str = "plan"

    def __post_init__(self) -> None:
        if self.free.ndim != 3 or self.free.shape[0] != len(self.floors) or not self.floors:
            raise InputError(f"walkable space: expected one (ny, nx) layer per floor, got "
                             f"{self.free.shape} for floors {self.floors}")
        if not (np.isfinite(self.cell_m) and self.cell_m > 0):
            raise InputError(f"walkable space: cell size must be positive, got {self.cell_m}")

    def layer(self, floor: int) -> int:
        """The layer of floor ``floor`` (InputError for a floor it does not have)."""
        if floor not in self.floors:
            raise InputError(f"walkable space has no floor {floor} (it has {list(self.floors)})")
        return self.floors.index(floor)

    def cells(self, xy_m: FloatArray) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.bool_]]:
        """Row, column of the cells holding ``xy_m`` and whether they are on the grid."""
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        j = np.floor((xy[:, 0] - self.origin_m[0]) / self.cell_m)
        i = np.floor((xy[:, 1] - self.origin_m[1]) / self.cell_m)
        ny, nx = self.free.shape[1:]
        on = np.isfinite(i) & np.isfinite(j) & (i >= 0) & (i < ny) & (j >= 0) & (j < nx)
        return np.where(on, i, 0).astype(np.int64), np.where(on, j, 0).astype(np.int64), on

    def is_free(self, xy_m: FloatArray, floor: int | NDArray[np.int64] = 0) -> NDArray[np.bool_]:
        """Whether each position is in a walkable cell of its floor."""
        i, j, on = self.cells(xy_m)
        fl = np.broadcast_to(np.asarray(floor), i.shape)
        lay = np.array([self.floors.index(int(f)) if int(f) in self.floors else -1 for f in fl])
        ok = on & (lay >= 0)
        out = np.zeros(len(i), bool)
        out[ok] = self.free[lay[ok], i[ok], j[ok]] > 0
        return out

    def area_m2(self, floor: int | None = None) -> float:
        """Walkable area of one floor (all floors: None), m²."""
        cells = self.free.sum() if floor is None else self.free[self.layer(floor)].sum()
        return float(cells) * self.cell_m ** 2

    def snap(self, xy_m: FloatArray, floor: int | NDArray[np.int64] = 0) -> FloatArray:
        """Map matching: positions outside walkable space moved to the nearest walkable cell
        centre of their floor (NaN rows stay NaN)."""
        from scipy.ndimage import distance_transform_edt

        xy = np.array(xy_m, dtype=float).reshape(-1, 2)
        fl = np.broadcast_to(np.asarray(floor), (len(xy),))
        bad = ~self.is_free(xy, fl) & np.isfinite(xy).all(axis=1)
        for f in sorted(set(fl[bad].tolist())):
            if f not in self.floors:
                continue
            lay = self.free[self.layer(int(f))]
            if not lay.any():
                continue
            _, (ii, jj) = distance_transform_edt(lay == 0, return_indices=True)
            rows = np.flatnonzero(bad & (fl == f))
            ny, nx = lay.shape
            c = self.cell_m
            fi = np.clip(np.floor((xy[rows, 1] - self.origin_m[1]) / c), 0, ny - 1).astype(int)
            fj = np.clip(np.floor((xy[rows, 0] - self.origin_m[0]) / c), 0, nx - 1).astype(int)
            ti, tj = ii[fi, fj], jj[fi, fj]
            xy[rows, 0] = self.origin_m[0] + (tj + 0.5) * c
            xy[rows, 1] = self.origin_m[1] + (ti + 0.5) * c
        return xy

    def match(self, xy_m: FloatArray, floor: int | NDArray[np.int64] = 0, radius_m: float = 4.0,
              grid_m: float | None = None) -> FloatArray:
        """Map matching of a track (rows in time order): each position moved, when it is not
        walkable or the previous matched position cannot reach it without crossing a wall, to
        the nearest position within ``radius_m`` that is walkable and reachable
        (:func:`pocketnav.walkable._kernels.match_track`; ``grid_m``: the candidates' lattice,
        default two cells)."""
        from pocketnav.walkable._kernels import match_track

        xy = np.array(xy_m, dtype=float).reshape(-1, 2)
        fl = np.broadcast_to(np.asarray(floor), (len(xy),))
        lay = np.array([self.floors.index(int(f)) if int(f) in self.floors else -1 for f in fl],
                       dtype=np.int64)
        g = 2 * self.cell_m if grid_m is None else float(grid_m)
        return np.asarray(match_track(xy, lay, self.free, self.origin_m[0], self.origin_m[1],
                                      self.cell_m, float(radius_m), g), dtype=float)

    def wall_crossings(self, xy_m: FloatArray, floor: int | NDArray[np.int64] = 0) -> int:
        """How many times the polyline ``xy_m`` (consecutive rows on the same floor, NaN rows
        skipped) properly crosses a wall of its floor: the plan's wall segments when it has them,
        else the boundary of the walkable cells (a leg with a blocked sample counts once)."""
        xy = np.asarray(xy_m, dtype=float).reshape(-1, 2)
        fl = np.broadcast_to(np.asarray(floor), (len(xy),)).astype(float)
        ok = np.isfinite(xy).all(axis=1)
        xy, fl = xy[ok], fl[ok]
        if len(xy) < 2:
            return 0
        same = fl[1:] == fl[:-1]
        p, q, f = xy[:-1][same], xy[1:][same], fl[:-1][same]
        if len(self.walls_m):
            n = 0
            for fv in np.unique(f):
                w = self.walls_m[self.walls_m[:, 4] == fv]
                m = f == fv
                n += int(segment_crossings(p[m], q[m], w[:, :4]).sum())
            return n
        n = 0
        for k in range(len(p)):
            d = float(np.hypot(*(q[k] - p[k])))
            s = np.linspace(0.0, 1.0, max(2, int(np.ceil(d / (self.cell_m / 4))) + 1))
            pts = p[k][None] + s[:, None] * (q[k] - p[k])[None]
            n += int(not self.is_free(pts, int(f[k])).all())
        return n

    def summary(self) -> dict[str, Any]:
        """What a result file records about it."""
        return {"source": self.source, "cell_m": self.cell_m, "floors": list(self.floors),
                "origin_m": list(self.origin_m), "shape": list(self.free.shape[1:]),
                "walkable_m2": {str(f): self.area_m2(f) for f in self.floors},
                "n_connectors": len(self.connectors), "n_walls": len(self.walls_m)}


def segment_crossings(p: FloatArray, q: FloatArray, walls: FloatArray) -> NDArray[np.int64]:
    """Per leg ``p[k] -> q[k]``, the number of wall segments ``(x0, y0, x1, y1)`` it properly
    crosses (orientation test; touching an end does not count)."""
    p = np.asarray(p, float).reshape(-1, 2)
    q = np.asarray(q, float).reshape(-1, 2)
    w = np.asarray(walls, float).reshape(-1, 4)
    if not len(p) or not len(w):
        return np.zeros(len(p), np.int64)
    a, b = w[None, :, :2], w[None, :, 2:]
    P, Q = p[:, None], q[:, None]

    def orient(u: Any, v: Any, r: Any) -> Any:
        return np.sign((v[..., 0] - u[..., 0]) * (r[..., 1] - u[..., 1])
                       - (v[..., 1] - u[..., 1]) * (r[..., 0] - u[..., 0]))

    hit = (orient(P, Q, a) * orient(P, Q, b) < 0) & (orient(a, b, P) * orient(a, b, Q) < 0)
    return hit.sum(axis=1).astype(np.int64)


def _grid(bounds: Sequence[float], cell_m: float, margin_m: float
          ) -> tuple[tuple[float, float], int, int]:
    x0, y0, x1, y1 = bounds
    ox, oy = x0 - margin_m, y0 - margin_m
    nx = int(np.ceil((x1 + margin_m - ox) / cell_m))
    ny = int(np.ceil((y1 + margin_m - oy) / cell_m))
    if nx * ny > 50_000_000:
        raise InputError(f"walkable space: {nx} x {ny} cells of {cell_m} m is too large "
                         "(use a coarser cell)")
    return (ox, oy), ny, nx


def _centres(origin: tuple[float, float], ny: int, nx: int, c: float) -> tuple[FloatArray, FloatArray]:
    return (np.asarray(origin[0] + (np.arange(nx) + 0.5) * c, dtype=np.float64),
            np.asarray(origin[1] + (np.arange(ny) + 0.5) * c, dtype=np.float64))


def inside_polygon(x: FloatArray, y: FloatArray, poly: FloatArray) -> NDArray[np.bool_]:
    """Even-odd rule: which points ``(x, y)`` (broadcast) are inside the polygon ``poly``."""
    pts = np.asarray(poly, float)
    inside = np.zeros(np.broadcast(x, y).shape, bool)
    n = len(pts)
    for k in range(n):
        (xa, ya), (xb, yb) = pts[k], pts[(k + 1) % n]
        if ya == yb:
            continue
        cond = (ya > y) != (yb > y)
        xc = xa + (y - ya) * (xb - xa) / (yb - ya)
        inside ^= cond & (x < xc)
    return inside


def mark_near_segments(free: NDArray[np.uint8], origin: tuple[float, float], c: float,
                       segs: FloatArray, radius_m: float, value: int) -> None:
    """Set the cells whose centre lies within ``radius_m`` of a segment ``(x0, y0, x1, y1)``
    to ``value`` (in place), each segment over its own bounding box only."""
    ny, nx = free.shape
    for x0, y0, x1, y1 in np.asarray(segs, float).reshape(-1, 4):
        j0 = max(int(np.floor((min(x0, x1) - radius_m - origin[0]) / c)), 0)
        j1 = min(int(np.ceil((max(x0, x1) + radius_m - origin[0]) / c)) + 1, nx)
        i0 = max(int(np.floor((min(y0, y1) - radius_m - origin[1]) / c)), 0)
        i1 = min(int(np.ceil((max(y0, y1) + radius_m - origin[1]) / c)) + 1, ny)
        if j0 >= j1 or i0 >= i1:
            continue
        cx = origin[0] + (np.arange(j0, j1) + 0.5) * c
        cy = origin[1] + (np.arange(i0, i1) + 0.5) * c
        X, Y = np.meshgrid(cx, cy)
        dx, dy = x1 - x0, y1 - y0
        L2 = dx * dx + dy * dy
        t = np.zeros_like(X) if L2 == 0 else np.clip(((X - x0) * dx + (Y - y0) * dy) / L2, 0, 1)
        d2 = (X - x0 - t * dx) ** 2 + (Y - y0 - t * dy) ** 2
        sub = free[i0:i1, j0:j1]
        sub[d2 < radius_m * radius_m] = value


def polyline_segments(lines: Sequence[Sequence[Sequence[float]]]) -> FloatArray:
    """(W, 4) segments of polylines."""
    out = [(p[k][0], p[k][1], p[k + 1][0], p[k + 1][1])
           for p in lines for k in range(len(p) - 1)]
    return np.array(out, float).reshape(-1, 4)


def from_plan(floors: Sequence[dict[str, Any]], connectors: FloatArray | None = None,
              cell_m: float = CELL_M, clear_m: float | None = None) -> WalkableSpace:
    """Walkable space of a floor plan.

    Parameters
    ----------
    floors : sequence of mapping
        Per floor: ``floor`` (int, default 0), ``outline`` (polygon, m) and ``walls`` (polylines,
        m). The outline's edges are walls too.
    connectors : (C, 5) float, optional
        ``x_m, y_m, radius_m, floor_a, floor_b`` (see :class:`WalkableSpace`).
    cell_m : float
        Raster cell, m.
    clear_m : float, optional
        Cells whose centre is closer than this to a wall are not walkable (default: one cell,
        the leak-proof value of the module docstring; less is refused).
    """
    if not floors:
        raise InputError("floor plan: no floor")
    clear = cell_m if clear_m is None else float(clear_m)
    if clear < cell_m:
        raise InputError(f"floor plan: clear_m {clear} m is below the cell {cell_m} m (walls would "
                         "leak)")
    outlines = [np.asarray(f["outline"], float).reshape(-1, 2) for f in floors]
    allp = np.vstack(outlines)
    origin, ny, nx = _grid((allp[:, 0].min(), allp[:, 1].min(), allp[:, 0].max(),
                            allp[:, 1].max()), cell_m, 2 * cell_m)
    cx, cy = _centres(origin, ny, nx, cell_m)
    X, Y = np.meshgrid(cx, cy)
    layers, walls, nums = [], [], []
    for f, out in zip(floors, outlines, strict=True):
        fl = int(f.get("floor", 0))
        if fl in nums:
            raise InputError(f"floor plan: floor {fl} given twice")
        nums.append(fl)
        free = inside_polygon(X, Y, out).astype(np.uint8)
        ring = np.vstack([out, out[:1]])
        segs = np.vstack([polyline_segments([ring.tolist()]),
                          polyline_segments(f.get("walls") or [])])
        mark_near_segments(free, origin, cell_m, segs, clear, 0)
        layers.append(free)
        walls.append(np.column_stack([segs, np.full(len(segs), fl)]))
    conn = np.zeros((0, 5)) if connectors is None else np.asarray(connectors, float).reshape(-1, 5)
    return WalkableSpace(np.stack(layers), origin, float(cell_m), tuple(nums), conn,
                         np.vstack(walls), "plan")


def from_session_plan(floor_plan: dict[str, Any] | None, cell_m: float = CELL_M
                      ) -> WalkableSpace | None:
    """The walkable space of a session's ``floor_plan`` (``meta.json``, one floor; None without)."""
    if not floor_plan or not floor_plan.get("outline"):
        return None
    return from_plan([{"floor": 0, "outline": floor_plan["outline"],
                       "walls": floor_plan.get("walls") or []}], cell_m=cell_m)


__all__ = ["WalkableSpace", "from_plan", "from_session_plan", "segment_crossings",
           "inside_polygon", "mark_near_segments", "polyline_segments", "CELL_M"]
