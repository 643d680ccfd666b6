"""Plane geometry of the simulator: walked paths with round turns, wall crossings.

A walk is a polyline of waypoints; at each interior waypoint the walker follows a circular arc of
radius ``r`` tangent to both segments (a fillet), so the heading is continuous and the turn rate is
``v / r`` during the turn. The arc radius is reduced where the segments are short (each arc uses at
most 45 % of an adjacent segment). With turn angle ``D`` the arc starts ``r tan(|D|/2)`` before the
waypoint and cuts the corner by ``(2 tan(|D|/2) - |D|) r`` of length.

A turn sharper than ``MAX_FILLET_DEG`` (up to a 180 deg turn-around) has no usable fillet; it is
walked as two half turns of ``D / 2`` at two points ``UTURN_WIDTH_M`` apart, centred on the
waypoint across the bisecting direction (a walker turning round in a corridor steps sideways a
little): the waypoint's arc length is the middle of that short connecting line.

Wall losses count the walls crossed by the straight segment device -> anchor (proper segment
intersection, orientation test).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

MAX_FILLET_DEG = 135.0
"""Sharpest turn walked as one fillet arc; sharper turns are two half turns (module docstring)."""
UTURN_WIDTH_M = 0.7
"""Distance between the two half turns of a sharp turn, m."""


@dataclass(frozen=True)
class PathGeometry:
    """A walked path as a sequence of lines and arcs, sampled by arc length.

    Attributes
    ----------
    s0_m : (K,) float
        Arc length at the start of each primitive, m.
    len_m : (K,) float
        Length of each primitive, m.
    p0_m : (K, 2) float
        Start point of each primitive, m.
    h0_rad : (K,) float
        Heading at the start of each primitive (from +x, counter-clockwise), rad.
    kappa_1pm : (K,) float
        Curvature (0 for a line, +-1/r for an arc, positive = left turn), 1/m.
    waypoint_s_m : (P,) float
        Arc length at which the walker is closest to each waypoint (the middle of its arc; 0 and the
        total length at the ends), m.
    """

    s0_m: FloatArray
    len_m: FloatArray
    p0_m: FloatArray
    h0_rad: FloatArray
    kappa_1pm: FloatArray
    waypoint_s_m: FloatArray

    @property
    def length_m(self) -> float:
        return float(self.s0_m[-1] + self.len_m[-1])

    def at(self, s_m: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Position and heading at arc lengths ``s_m``.

        Returns
        -------
        x_m, y_m, heading_rad : (N,) float
            Heading unwrapped along the path (continuous).
        """
        s = np.clip(np.asarray(s_m, float), 0.0, self.length_m)
        k = np.clip(np.searchsorted(self.s0_m, s, side="right") - 1, 0, len(self.s0_m) - 1)
        u = s - self.s0_m[k]
        h0, kap = self.h0_rad[k], self.kappa_1pm[k]
        h = h0 + kap * u
        line = kap == 0.0
        safe = np.where(line, 1.0, kap)
        dx = np.where(line, u * np.cos(h0), (np.sin(h) - np.sin(h0)) / safe)
        dy = np.where(line, u * np.sin(h0), (np.cos(h0) - np.cos(h)) / safe)
        return self.p0_m[k, 0] + dx, self.p0_m[k, 1] + dy, h


def expand_sharp_turns(waypoints_m: FloatArray) -> tuple[FloatArray, list[tuple[int, int]]]:
    """Replace each waypoint with a turn sharper than ``MAX_FILLET_DEG`` by two points
    ``UTURN_WIDTH_M`` apart (module docstring).

    Returns
    -------
    points_m : (P', 2) float
    index : list of (first, last)
        For each original waypoint, its first and last index in ``points_m``.
    """
    p = np.asarray(waypoints_m, float)
    d = np.diff(p, axis=0)
    hd = np.arctan2(d[:, 1], d[:, 0])
    turn = np.angle(np.exp(1j * np.diff(hd)))
    out: list[FloatArray] = []
    index: list[tuple[int, int]] = []
    for i in range(len(p)):
        if 0 < i < len(p) - 1 and abs(turn[i - 1]) > np.radians(MAX_FILLET_DEG):
            h = hd[i - 1] + 0.5 * turn[i - 1]
            off = 0.5 * UTURN_WIDTH_M * np.array([np.cos(h), np.sin(h)])
            index.append((len(out), len(out) + 1))
            out += [p[i] - off, p[i] + off]
        else:
            index.append((len(out), len(out)))
            out.append(p[i])
    return np.array(out), index


def build_path(waypoints_m: FloatArray, turn_radius_m: float) -> PathGeometry:
    """Lines and fillet arcs through ``waypoints_m`` ((P, 2), m); sharp turns as two half turns."""
    p, index = expand_sharp_turns(np.asarray(waypoints_m, float))
    d = np.diff(p, axis=0)
    seg = np.hypot(d[:, 0], d[:, 1])
    hd = np.arctan2(d[:, 1], d[:, 0])
    n_wp = len(p)
    turn = np.angle(np.exp(1j * np.diff(hd)))  # (P-2,) signed turn at interior waypoints
    tang = np.zeros(n_wp)  # tangent length cut before/after each waypoint
    rad = np.zeros(n_wp)
    for i in range(1, n_wp - 1):
        a = abs(turn[i - 1])
        if a < 1e-9:
            continue
        t_half = np.tan(a / 2.0)
        r = min(turn_radius_m, 0.45 * min(seg[i - 1], seg[i]) / t_half)
        rad[i], tang[i] = r, r * t_half
    s0, ln, p0, h0, kap = [], [], [], [], []
    wp_s = np.zeros(n_wp)
    s = 0.0
    for i in range(n_wp - 1):
        start = p[i] + tang[i] * np.array([np.cos(hd[i]), np.sin(hd[i])])
        line_len = seg[i] - tang[i] - tang[i + 1]
        s0.append(s)
        ln.append(line_len)
        p0.append(start)
        h0.append(hd[i])
        kap.append(0.0)
        s += line_len
        if i + 1 < n_wp - 1:
            j = i + 1
            if rad[j] > 0:
                arc = rad[j] * abs(turn[j - 1])
                arc_start = p[j] - tang[j] * np.array([np.cos(hd[i]), np.sin(hd[i])])
                s0.append(s)
                ln.append(arc)
                p0.append(arc_start)
                h0.append(hd[i])
                kap.append(np.sign(turn[j - 1]) / rad[j])
                wp_s[j] = s + arc / 2.0
                s += arc
            else:
                wp_s[j] = s
    wp_s[-1] = s
    wp_orig = np.array([0.5 * (wp_s[a] + wp_s[b]) for a, b in index])
    return PathGeometry(np.array(s0), np.array(ln), np.array(p0), np.unwrap(np.array(h0)),
                        np.array(kap), wp_orig)


def walked_length_m(waypoints_m: FloatArray, turn_radius_m: float) -> float:
    """Length of the walked path (lines + turn arcs) through the waypoints, m."""
    return build_path(waypoints_m, turn_radius_m).length_m


def wall_loss_db(
    a_m: FloatArray, b_m: FloatArray, segments_m: FloatArray, loss_db: FloatArray
) -> FloatArray:
    """Total loss of the walls crossed by each segment ``a -> b``.

    Parameters
    ----------
    a_m, b_m : (M, 2) float
        Segment ends (device, anchor), m.
    segments_m : (W, 4) float
        Walls ``x0, y0, x1, y1``, m.
    loss_db : (W,) float
        Loss of each wall, dB.

    Returns
    -------
    (M,) float
        Sum of the losses of the crossed walls, dB.
    """
    a = np.asarray(a_m, float)
    b = np.asarray(b_m, float)
    if len(segments_m) == 0 or len(a) == 0:
        return np.zeros(len(a))
    c = segments_m[None, :, 0:2]
    d = segments_m[None, :, 2:4]
    a_, b_ = a[:, None, :], b[:, None, :]

    def orient(p, q, r):  # noqa: ANN001, ANN202 - broadcasting helper
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0])

    o1 = orient(a_, b_, c)
    o2 = orient(a_, b_, d)
    o3 = orient(c, d, a_)
    o4 = orient(c, d, b_)
    cross = (o1 * o2 < 0) & (o3 * o4 < 0)
    return cross.astype(np.float64) @ np.asarray(loss_db, float)


def outside_distance_m(points_m: FloatArray, polygon_m: FloatArray) -> FloatArray:
    """Distance of each point outside a polygon (0 inside or on it), m.

    Parameters
    ----------
    points_m : (N, 2) array
        Points, floor frame, m.
    polygon_m : (K, 2) array
        Polygon vertices (closed implicitly), floor frame, m.
    """
    p = np.asarray(points_m, float).reshape(-1, 2)
    a = np.asarray(polygon_m, float).reshape(-1, 2)
    b = np.roll(a, -1, axis=0)
    x, y = p[:, :1], p[:, 1:]
    # even-odd rule: a horizontal ray to +x crosses the edges (a, b) an odd number of times
    straddle = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    inside = np.sum(straddle & (x < x_cross), axis=1) % 2 == 1
    d = b - a
    t = np.clip(((x - a[:, 0]) * d[:, 0] + (y - a[:, 1]) * d[:, 1])
                / np.maximum(np.sum(d * d, axis=1), 1e-300), 0.0, 1.0)
    dist = np.min(np.hypot(x - (a[:, 0] + t * d[:, 0]), y - (a[:, 1] + t * d[:, 1])), axis=1)
    return np.where(inside, 0.0, dist)


ANCHOR_MAX_OUTSIDE_M = 50.0
"""An anchor may stand outside the floor outline (a neighbouring room or building) by at most this
or the outline's bounding-box diagonal, whichever is larger: further away it is a unit or
coordinate mistake (x = 4500 m on a 50 m floor), not an access point the walker hears."""

WALK_TOLERANCE_M = 0.5
"""How far outside the floor outline a waypoint or walked segment may be (drawing slack), m."""


def anchor_too_far(x_m: float, y_m: float, outline_m: Sequence[Sequence[float]]) -> str:
    """Why an anchor at ``(x_m, y_m)`` is not plausible for the floor ``outline_m`` (see
    :data:`ANCHOR_MAX_OUTSIDE_M`), or ``""``."""
    o = np.asarray(outline_m, float)
    limit = max(ANCHOR_MAX_OUTSIDE_M, float(np.hypot(*np.ptp(o, axis=0))))
    d = float(outside_distance_m(np.array([[x_m, y_m]]), o)[0])
    if d <= limit:
        return ""
    return (f"anchor at ({x_m:g}, {y_m:g}) m is {d:.0f} m outside floor.outline (at most "
            f"{limit:.0f} m: coordinates are metres in the floor frame)")


def walk_outside(waypoints_m: Sequence[Sequence[float]], outline_m: Sequence[Sequence[float]]
                 ) -> tuple[str, str]:
    """``("[i]", why)`` for the first waypoint more than :data:`WALK_TOLERANCE_M` outside the
    outline, ``("", why)`` for a segment that leaves it (an L-shaped floor; sampled every 0.5 m),
    ``("", "")`` when the walk stays inside."""
    p = np.asarray(waypoints_m, float)
    o = np.asarray(outline_m, float)
    d = outside_distance_m(p, o)
    if np.any(d > WALK_TOLERANCE_M):
        i = int(np.argmax(d > WALK_TOLERANCE_M))
        return f"[{i}]", (f"waypoint ({p[i, 0]:g}, {p[i, 1]:g}) m is {d[i]:.1f} m outside "
                          f"floor.outline (x {o[:, 0].min():g}..{o[:, 0].max():g}, y "
                          f"{o[:, 1].min():g}..{o[:, 1].max():g} m)")
    for i in range(len(p) - 1):
        n = max(2, int(np.ceil(np.hypot(*(p[i + 1] - p[i])) / 0.5)) + 1)
        seg = p[i] + np.linspace(0.0, 1.0, n)[:, None] * (p[i + 1] - p[i])
        if np.any(outside_distance_m(seg, o) > WALK_TOLERANCE_M):
            return "", f"the segment from waypoint {i} to {i + 1} leaves floor.outline"
    return "", ""
