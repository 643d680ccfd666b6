"""The plan file: a building's floors as line segments or as a raster image (``docs/map_aware.md``).

``plan.json`` (format ``pocketnav-plan``, version 1)::

    {"format": "pocketnav-plan", "version": 1, "cell_m": 0.2,
     "floors": [
       {"floor": 0, "outline": [[x_m, y_m], ...], "walls": [[[x_m, y_m], [x_m, y_m], ...], ...]},
       {"floor": 1, "raster": {"file": "floor1.pgm", "walkable_from": 0.5,
                               "tie_points": [[col, row, x_m, y_m], [col, row, x_m, y_m]]}}],
     "connectors": [{"kind": "stairs", "x_m": 10.0, "y_m": 4.0, "radius_m": 2.0,
                     "floors": [0, 1]}]}

A vector floor is an outline polygon (its edges are walls) and wall polylines, in metres. A raster
floor is a PGM image (``P2`` or ``P5``, path relative to the plan file) whose pixels at or above
``walkable_from`` (a share of the image's maximum value, default 0.5) are walkable (white = floor, black = wall), placed by two tie points (pixel
column and row of a pixel centre, and its position in metres): they fix scale, rotation and
offset. Connectors (``stairs`` or ``lift``) join two floors within ``radius_m`` of a point.
Every error names the file, the line where JSON allows and what was expected.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.csvio import read_json
from pocketnav.errors import InputError
from pocketnav.walkable import (
    CELL_M,
    WalkableSpace,
    _grid,
    inside_polygon,
    mark_near_segments,
    polyline_segments,
)

FORMAT_NAME = "pocketnav-plan"
FORMAT_VERSION = 1
CONNECTOR_KINDS = ("stairs", "lift")


def _points(v: Any, what: str, path: Path, min_n: int) -> NDArray[np.float64]:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        a = np.zeros((0, 0))
    if a.ndim != 2 or a.shape[1] != 2 or len(a) < min_n or not np.all(np.isfinite(a)):
        raise InputError(f"{what}: expected at least {min_n} [x_m, y_m] points of finite numbers",
                         path)
    return a


def read_pgm(path: Path) -> NDArray[np.float64]:
    """A PGM image (``P2`` ASCII or ``P5`` binary) as (rows, cols) values in [0, 1]."""
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise InputError(f"cannot read the raster image ({e.strerror or e})", path) from None
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4 and pos < len(raw):  # magic, width, height, maxval (with # comments)
        while pos < len(raw) and raw[pos:pos + 1].isspace():
            pos += 1
        if raw[pos:pos + 1] == b"#":
            while pos < len(raw) and raw[pos:pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(raw) and not raw[pos:pos + 1].isspace():
            pos += 1
        tokens.append(raw[start:pos])
    if len(tokens) < 4 or tokens[0] not in (b"P2", b"P5"):
        raise InputError("expected a PGM image (P2 or P5 header: magic, width, height, maxval)",
                         path)
    try:
        w, h, mx = (int(t) for t in tokens[1:4])
    except ValueError:
        raise InputError("PGM header: width, height and maxval must be integers", path) from None
    if w < 1 or h < 1 or not 0 < mx < 65536:
        raise InputError(f"PGM header: bad size {w} x {h} or maxval {mx}", path)
    if tokens[0] == b"P5":
        body = raw[pos + 1:]
        dt = np.dtype(">u2") if mx > 255 else np.dtype("u1")
        if len(body) < w * h * dt.itemsize:
            raise InputError(f"PGM: expected {w * h} pixels, the file is truncated", path)
        img = np.frombuffer(body[:w * h * dt.itemsize], dtype=dt).astype(float)
    else:
        try:
            img = np.array(raw[pos:].split(), dtype=float)
        except ValueError:
            raise InputError("PGM (P2): pixel values must be integers", path) from None
        if len(img) < w * h:
            raise InputError(f"PGM: expected {w * h} pixels, found {len(img)}", path)
        img = img[:w * h]
    return np.asarray(img.reshape(h, w) / mx, dtype=np.float64)


def _ties(ties: Any, path: Path, what: str) -> tuple[complex, complex]:
    """The similarity ``z_m = a z_px + b`` (complex numbers: x + iy, pixel col + i row) of two
    tie points."""
    try:
        t = np.asarray(ties, dtype=float)
    except (TypeError, ValueError):
        t = np.zeros((0, 0))
    if t.shape != (2, 4) or not np.all(np.isfinite(t)):
        raise InputError(f"{what}.tie_points: expected two [col, row, x_m, y_m] tie points", path)
    p0, p1 = complex(t[0, 0], t[0, 1]), complex(t[1, 0], t[1, 1])
    m0, m1 = complex(t[0, 2], t[0, 3]), complex(t[1, 2], t[1, 3])
    if abs(p1 - p0) == 0 or abs(m1 - m0) == 0:
        raise InputError(f"{what}.tie_points: the two tie points must differ (in pixels and in "
                         "metres)", path)
    a = (m1 - m0) / (p1 - p0)
    return a, m0 - a * p0


def read_plan(path: str | Path, cell_m: float | None = None) -> WalkableSpace:
    """The walkable space of a plan file (module docstring); InputError naming the file and what
    was expected for anything malformed."""
    path = Path(path)
    data = read_json(path, "a plan file (JSON)")
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        raise InputError(f"expected a JSON object with \"format\": \"{FORMAT_NAME}\"", path)
    if data.get("version") != FORMAT_VERSION:
        raise InputError(f"plan version {data.get('version')!r}: expected {FORMAT_VERSION}", path)
    c = float(cell_m if cell_m is not None else data.get("cell_m", CELL_M))
    if not (np.isfinite(c) and 0.01 <= c <= 5):
        raise InputError(f"cell_m: expected a cell between 0.01 and 5 m, got {c}", path)
    floors = data.get("floors")
    if not isinstance(floors, list) or not floors:
        raise InputError("floors: expected a non-empty list of floors", path)
    parsed: list[tuple[int, str, Any]] = []
    corners: list[NDArray[np.float64]] = []
    for k, f in enumerate(floors):
        what = f"floors[{k}]"
        if not isinstance(f, dict):
            raise InputError(f"{what}: expected an object", path)
        fl = f.get("floor", 0)
        if not isinstance(fl, int) or isinstance(fl, bool):
            raise InputError(f"{what}.floor: expected an integer, got {fl!r}", path)
        if fl in [p[0] for p in parsed]:
            raise InputError(f"{what}: floor {fl} given twice", path)
        if ("raster" in f) == ("outline" in f):
            raise InputError(f"{what}: expected either \"outline\" (+ \"walls\") or \"raster\"",
                             path)
        if "outline" in f:
            out = _points(f["outline"], f"{what}.outline", path, 3)
            walls = f.get("walls") or []
            if not isinstance(walls, list):
                raise InputError(f"{what}.walls: expected a list of polylines", path)
            wl = [_points(w, f"{what}.walls[{i}]", path, 2) for i, w in enumerate(walls)]
            parsed.append((fl, "vector", (out, wl)))
            corners.append(out)
        else:
            r = f["raster"]
            if not isinstance(r, dict) or not isinstance(r.get("file"), str):
                raise InputError(f"{what}.raster: expected {{\"file\": \"image.pgm\", "
                                 "\"tie_points\": [...]}}", path)
            img = read_pgm(path.parent / r["file"])
            a, b = _ties(r.get("tie_points"), path, f"{what}.raster")
            try:
                thr = float(r.get("walkable_from", 0.5))
            except (TypeError, ValueError):
                thr = float("nan")
            if not 0 < thr <= 1:
                raise InputError(f"{what}.raster.walkable_from: expected a share of the image's "
                                 f"maximum in (0, 1], got {r.get('walkable_from')!r}", path)
            h, w = img.shape
            cz = np.array([a * complex(x, y) + b for x, y in
                           ((-0.5, -0.5), (w - 0.5, -0.5), (-0.5, h - 0.5), (w - 0.5, h - 0.5))])
            corners.append(np.column_stack([cz.real, cz.imag]))
            parsed.append((fl, "raster", (img, a, b, thr)))
    allp = np.vstack(corners)
    origin, ny, nx = _grid((allp[:, 0].min(), allp[:, 1].min(), allp[:, 0].max(),
                            allp[:, 1].max()), c, 2 * c)
    X, Y = np.meshgrid(origin[0] + (np.arange(nx) + 0.5) * c, origin[1] + (np.arange(ny) + 0.5) * c)
    layers, walls, nums = [], [], []
    for fl, kind, val in parsed:
        if kind == "vector":
            out, wl = val
            free = inside_polygon(X, Y, out).astype(np.uint8)
            ring = np.vstack([out, out[:1]])
            segs = np.vstack([polyline_segments([ring.tolist()]),
                              polyline_segments([w.tolist() for w in wl])])
            mark_near_segments(free, origin, c, segs, c, 0)
            walls.append(np.column_stack([segs, np.full(len(segs), fl)]))
        else:
            img, a, b, thr = val
            zp = ((X + 1j * Y) - b) / a  # pixel coordinates of each cell centre
            col, row = np.rint(zp.real).astype(int), np.rint(zp.imag).astype(int)
            on = (col >= 0) & (row >= 0) & (col < img.shape[1]) & (row < img.shape[0])
            free = np.zeros((ny, nx), np.uint8)
            free[on] = img[row[on], col[on]] >= thr
        layers.append(free)
        nums.append(fl)
    conn = _connectors(data.get("connectors") or [], path, set(nums))
    src = "plan" if all(p[1] == "vector" for p in parsed) else "plan-raster"
    return WalkableSpace(np.stack(layers), origin, c, tuple(nums), conn,
                         np.vstack(walls) if walls else np.zeros((0, 5)), src)


def _connectors(items: Any, path: Path, floors: set[int]) -> NDArray[np.float64]:
    if not isinstance(items, list):
        raise InputError("connectors: expected a list", path)
    rows = []
    for k, cn in enumerate(items):
        what = f"connectors[{k}]"
        if not isinstance(cn, dict) or cn.get("kind") not in CONNECTOR_KINDS:
            raise InputError(f"{what}: expected an object with kind one of {CONNECTOR_KINDS}", path)
        try:
            x, y, r = float(cn["x_m"]), float(cn["y_m"]), float(cn["radius_m"])
            fa, fb = cn["floors"]
        except (KeyError, TypeError, ValueError):
            raise InputError(f"{what}: expected x_m, y_m, radius_m and floors [a, b]", path) from None
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(r) and r > 0):
            raise InputError(f"{what}: x_m, y_m must be finite and radius_m > 0", path)
        if fa not in floors or fb not in floors or fa == fb:
            raise InputError(f"{what}.floors: expected two different floors of the plan "
                             f"({sorted(floors)}), got {[fa, fb]}", path)
        rows.append([x, y, r, fa, fb])
    return np.array(rows, float).reshape(-1, 5)


__all__ = ["read_plan", "read_pgm", "FORMAT_NAME", "FORMAT_VERSION"]
