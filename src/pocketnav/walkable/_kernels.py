"""Compiled kernels of the walkable space (private): the wall rule of a straight move and the
map matching of a track (:meth:`pocketnav.walkable.WalkableSpace.match`). The particle filter's
kernels (:mod:`pocketnav.fusion._pf_kernels`) use the same wall rule from here.

Wall rule (:func:`step_ok`): a move is sampled every quarter cell; it is refused when it goes from
a walkable cell into a blocked one (or off the grid). A point outside walkable space may move until
it re-enters.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pocketnav.jit import njit

FloatArray = NDArray[np.float64]


@njit(cache=True)
def cell_free(free: NDArray[np.uint8], lay: int, x: float, y: float, ox: float, oy: float,
              c: float) -> bool:
    j = int(np.floor((x - ox) / c))
    i = int(np.floor((y - oy) / c))
    if i < 0 or j < 0 or i >= free.shape[1] or j >= free.shape[2]:
        return False
    return free[lay, i, j] > 0


@njit(cache=True)
def step_ok(free: NDArray[np.uint8], lay: int, x0: float, y0: float, x1: float, y1: float,
            ox: float, oy: float, c: float) -> bool:
    """The wall rule of the module docstring for the move (x0, y0) -> (x1, y1) on layer ``lay``."""
    inside = cell_free(free, lay, x0, y0, ox, oy, c)
    d = np.hypot(x1 - x0, y1 - y0)
    n = int(np.ceil(d / (0.25 * c)))
    for s in range(1, n + 1):
        t = s / n
        f = cell_free(free, lay, x0 + t * (x1 - x0), y0 + t * (y1 - y0), ox, oy, c)
        if inside and not f:
            return False
        if f:
            inside = True
    return True


@njit(cache=True)
def nearest_reachable(free: NDArray[np.uint8], lay: int, x0: float, y0: float, x: float, y: float,
                      ox: float, oy: float, c: float, radius_m: float, grid_m: float
                      ) -> tuple[float, float, bool]:
    """The point of a ``grid_m`` lattice within ``radius_m`` around (x, y) nearest to it that is
    walkable and that (x0, y0) reaches under the wall rule; ``found`` False (and (x0, y0)) when
    there is none."""
    return nearest_on_lattice(free, lay, x0, y0, x, y, ox, oy, c, radius_m, grid_m, True)


@njit(cache=True)
def nearest_on_lattice(free: NDArray[np.uint8], lay: int, x0: float, y0: float, x: float,
                       y: float, ox: float, oy: float, c: float, radius_m: float, grid_m: float,
                       reach: bool) -> tuple[float, float, bool]:
    """The point of a ``grid_m`` lattice within ``radius_m`` around (x, y) nearest to it that is
    walkable and, with ``reach``, that (x0, y0) reaches under the wall rule (the first in lattice
    order among equals); ``found`` False (and (x0, y0)) when there is none."""
    m = int(np.ceil(radius_m / grid_m))
    best = np.inf
    bx, by = x0, y0
    for a in range(-m, m + 1):
        for b in range(-m, m + 1):
            d2 = (a * grid_m) ** 2 + (b * grid_m) ** 2
            if d2 > radius_m * radius_m or d2 >= best:
                continue
            cx, cy = x + a * grid_m, y + b * grid_m
            if cell_free(free, lay, cx, cy, ox, oy, c) and (
                    not reach or step_ok(free, lay, x0, y0, cx, cy, ox, oy, c)):
                best, bx, by = d2, cx, cy
    return bx, by, bool(np.isfinite(best))


@njit(cache=True)
def match_track(xy: FloatArray, lay: NDArray[np.int64], free: NDArray[np.uint8], ox: float,
                oy: float, c: float, radius_m: float, grid_m: float) -> FloatArray:
    """Greedy map matching: each point in turn stays where it is when it is walkable and the
    matched previous point reaches it under the wall rule; else it moves to the nearest candidate
    (a ``grid_m`` lattice within ``radius_m`` around it) that is walkable and reachable; else to
    the nearest walkable candidate; else it stays. NaN rows stay NaN and restart the chain."""
    n = xy.shape[0]
    out = xy.copy()
    have = False
    px, py, pl = 0.0, 0.0, -1
    for k in range(n):
        x, y, L = xy[k, 0], xy[k, 1], lay[k]
        if not (np.isfinite(x) and np.isfinite(y)) or L < 0:
            have = False
            continue
        chain = have and pl == L
        if cell_free(free, L, x, y, ox, oy, c) and (
                not chain or step_ok(free, L, px, py, x, y, ox, oy, c)):
            out[k, 0], out[k, 1] = x, y
        else:  # the nearest reachable lattice point, else the nearest walkable one, else stay
            bx, by, ok = nearest_on_lattice(free, L, px, py, x, y, ox, oy, c, radius_m, grid_m,
                                            chain)
            if not ok and chain:
                bx, by, ok = nearest_on_lattice(free, L, px, py, x, y, ox, oy, c, radius_m,
                                                grid_m, False)
            if ok:
                out[k, 0], out[k, 1] = bx, by
        px, py, pl = out[k, 0], out[k, 1], L
        have = True
    return out
