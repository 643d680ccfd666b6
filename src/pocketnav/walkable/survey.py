"""Walkable space learnt from survey walks, for a venue without a plan.

Corridors are the union of the walked reference paths (the straight segments between consecutive
landmarks of one floor) widened by a learnt width: every cell whose centre lies within half the
width of a segment is walkable. Doors are where walks pass from one corridor into another: the
walked segments run through them, so the union holds the passage, and nothing else joins two
corridors. Floors join at connectors: where a survey walk's consecutive landmarks change floor
(stairs or a lift), a disc around each of the two landmarks.

The width (:func:`learn_width`): how far walkers stray from the straight line between two
landmarks: the ``quantile`` of the lateral distances of the walked positions (e.g. dead-reckoned
steps fitted to the two landmarks) to their segment, doubled, plus the clearance a walker keeps
from a wall on each side (``WALL_CLEARANCE_M``), within ``[MIN_WIDTH_M, MAX_WIDTH_M]``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.walkable import WalkableSpace, _grid, mark_near_segments

FloatArray = NDArray[np.float64]

SURVEY_CELL_M = 0.25
MIN_WIDTH_M = 1.5
MAX_WIDTH_M = 8.0
CONNECTOR_RADIUS_M = 4.0
WALL_CLEARANCE_M = 0.5
"""How far from a wall the outermost walked line runs, m (a shoulder's width)."""


def lateral_offsets(points_m: FloatArray, a_m: FloatArray, b_m: FloatArray) -> FloatArray:
    """Distance of each point to the segment ``a -> b``, m."""
    p = np.asarray(points_m, float).reshape(-1, 2)
    a, b = np.asarray(a_m, float), np.asarray(b_m, float)
    d = b - a
    L2 = float(d @ d)
    t = np.zeros(len(p)) if L2 == 0 else np.clip((p - a) @ d / L2, 0.0, 1.0)
    return np.asarray(np.hypot(*(p - a - t[:, None] * d).T), dtype=float)


def learn_width(walked: Sequence[FloatArray], chords: Sequence[tuple[FloatArray, FloatArray]],
                quantile: float = 0.99) -> float:
    """The corridor width (module docstring) from walked positions and their segments
    (``walked[k]`` belongs to ``chords[k]``)."""
    if len(walked) != len(chords):
        raise InputError("learn_width: one segment per walked stretch expected")
    off = [lateral_offsets(w, a, b) for w, (a, b) in zip(walked, chords, strict=True) if len(w)]
    if not off:
        return MIN_WIDTH_M
    q = float(np.quantile(np.concatenate(off), quantile))
    return float(np.clip(2.0 * (q + WALL_CLEARANCE_M), MIN_WIDTH_M, MAX_WIDTH_M))


def fitted_stretch(rel_m: FloatArray, a_m: FloatArray, b_m: FloatArray) -> FloatArray:
    """Dead-reckoned positions ``rel_m`` (starting at the origin, the first landmark) mapped by
    the similarity that takes their start and end onto ``a`` and ``b`` (scale and heading errors
    of the stretch removed)."""
    z = np.asarray(rel_m, float) @ np.array([1.0, 1j])
    if len(z) < 2 or abs(z[-1] - z[0]) < 1e-9:
        return np.zeros((0, 2))
    za, zb = complex(*a_m), complex(*b_m)
    s = (zb - za) / (z[-1] - z[0])
    w = za + s * (z - z[0])
    return np.column_stack([w.real, w.imag])


def from_corridors(segments: FloatArray, seg_floor: NDArray[np.int64], width_m: float,
                   connectors: FloatArray | None = None, cell_m: float = SURVEY_CELL_M,
                   floors: Sequence[int] | None = None) -> WalkableSpace:
    """Walkable space of corridor segments ``[a_x, a_y, u_x, u_y, length]`` (per segment floor
    ``seg_floor``) widened to ``width_m``; ``connectors`` as in
    :class:`~pocketnav.walkable.WalkableSpace`; ``floors``: the layers (default the segments')."""
    seg = np.asarray(segments, float).reshape(-1, 5)
    sf = np.asarray(seg_floor, np.int64).reshape(-1)
    if len(seg) != len(sf):
        raise InputError("from_corridors: one floor per segment expected")
    if not (np.isfinite(width_m) and width_m > 0):
        raise InputError(f"from_corridors: width must be positive, got {width_m}")
    fl = tuple(sorted(set(sf.tolist()) | set(floors or ())))
    if not fl:
        raise InputError("from_corridors: no corridor segment (no survey walk with two landmarks "
                         "on one floor)")
    ends = np.column_stack([seg[:, 0], seg[:, 1], seg[:, 0] + seg[:, 4] * seg[:, 2],
                            seg[:, 1] + seg[:, 4] * seg[:, 3]])
    conn = np.zeros((0, 5)) if connectors is None else np.asarray(connectors, float).reshape(-1, 5)
    disc = conn[np.isfinite(conn[:, 2])]  # an infinite radius is "anywhere": no disc, no grid
    pts = np.vstack([ends[:, :2], ends[:, 2:], disc[:, :2]]) if len(ends) else disc[:, :2]
    if not len(pts):
        raise InputError("from_corridors: no corridor segment nor connector to place the grid on")
    r = 0.5 * width_m
    origin, ny, nx = _grid((pts[:, 0].min(), pts[:, 1].min(), pts[:, 0].max(), pts[:, 1].max()),
                           cell_m, r + max(CONNECTOR_RADIUS_M, float(disc[:, 2].max())
                                           if len(disc) else 0.0) + 2 * cell_m)
    layers = []
    for f in fl:
        free = np.zeros((ny, nx), np.uint8)
        mark_near_segments(free, origin, cell_m, ends[sf == f], r, 1)
        for cx, cy, cr, fa, fb in disc:  # the connector discs are walkable on both floors
            if f in (int(fa), int(fb)):
                mark_near_segments(free, origin, cell_m, np.array([[cx, cy, cx, cy]]), cr, 1)
        layers.append(free)
    return WalkableSpace(np.stack(layers), origin, float(cell_m), fl, conn, np.zeros((0, 5)),
                         "survey")


__all__ = ["learn_width", "from_corridors", "fitted_stretch", "lateral_offsets",
           "MIN_WIDTH_M", "MAX_WIDTH_M", "CONNECTOR_RADIUS_M"]
