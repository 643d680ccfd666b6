"""Where to put N more transmitters: candidate positions and the greedy search.

Candidates
    ``grid``: points every ``spacing_m`` along each wall segment of the floor (transmitters are
    mounted on walls), or, on a floor without walls (a venue), the walkable cells every
    ``spacing_m``. A file: one candidate per line, ``x_m,y_m`` or ``x_m,y_m,floor`` (a header line
    and ``#`` comments allowed); each must lie on the floor's outline, within ``ON_WALL_M`` of a
    wall when the floor has walls, and not in a room marked out of bounds.
Search
    Greedy: each step adds the candidate that lowers the objective most (ties: the first
    candidate), so the result depends only on the inputs. Objectives over the walkable cells
    (``over="floor"``, every heading) or over the epochs of the building's walks on the floor
    (``over="walks"``, each at the walk's heading: where people are expected to walk):
    ``mean`` or ``p90`` of the position bound (:func:`pocketnav.plan.bounds.trace_bound`, capped at
    :data:`pocketnav.plan.bounds.CAP_M`), or ``uncovered``, the area (m^2; along walks the
    seconds of walking) where fewer than 3 transmitters are heard on average. Each step's
    objective gives the diminishing-returns curve.
    Exchange (``exchange=True``, after the greedy): each chosen transmitter in turn is replaced by
    the free candidate that lowers the objective most, when one lowers it; passes are repeated
    until a pass swaps none (at most :data:`MAX_PASSES`). Deterministic as the greedy; the
    objective can only decrease.
    A new transmitter takes the median ``P0``, exponent, shadowing std and miss probability of the
    existing ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.csvio import read_bytes
from pocketnav.errors import InputError
from pocketnav.plan import _kernels as K
from pocketnav.plan.bounds import (
    CAP_M,
    HEADINGS,
    floor_grid,
    gh_nodes,
    point_terms,
    rx_arrays,
    trace_bound,
    wall_losses,
)
from pocketnav.plan.building import Building, Receiver, Transmitters, segment_distance_m

FloatArray = NDArray[np.float64]

OBJECTIVES = ("mean", "p90", "uncovered")
OVER = ("floor", "walks")
MAX_PASSES = 5
"""Exchange passes at most (each tries every chosen transmitter once)."""
ON_WALL_M = 0.3
"""A file's candidate counts as wall-mounted this close to a wall, m."""


def grid_candidates(b: Building, level: int, spacing_m: float = 2.0) -> FloatArray:
    """Wall-mounted (or, without walls, walkable) candidate points of a floor (module docstring)."""
    f = b.floor(level)
    pts = []
    if len(f.segments_m):
        for x0, y0, x1, y1 in f.segments_m:
            n = max(1, int(np.floor(np.hypot(x1 - x0, y1 - y0) / spacing_m)))
            t = (np.arange(n) + 0.5) / n
            pts.append(np.column_stack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)]))
        p = np.unique(np.round(np.vstack(pts), 3), axis=0)
        p = p[_allowed(b, level, p)]
    else:
        p = floor_grid(b, level, spacing_m).xy_walkable
    if not len(p):
        raise InputError(f"floor {level} has no candidate position (every wall is in a room marked "
                         "out of bounds)", b.source)
    return p


def _allowed(b: Building, level: int, p: FloatArray) -> NDArray[np.bool_]:
    from pocketnav.sim.geometry import outside_distance_m

    f = b.floor(level)
    ok = ~f.excluded(p)
    if f.outline_m is not None:
        ok &= outside_distance_m(p, f.outline_m) <= 1e-6
    return ok


def read_candidates(path: str | Path, b: Building, level: int) -> FloatArray:
    """Candidates of floor ``level`` from a file (module docstring); errors name the line."""
    path = Path(path)
    text = read_bytes(path, "candidate file").decode("utf-8", errors="replace")
    rows: list[tuple[float, float]] = []
    f = b.floor(level)
    first = True
    for i, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = [s.strip() for s in line.split(",")]
        header, first = first and len(parts) in (2, 3) and not any(_num(s) for s in parts), False
        if header:
            continue
        try:
            vals = [float(s) for s in parts]
        except ValueError:
            raise InputError(f"expected 'x_m,y_m' or 'x_m,y_m,floor' numbers, got {raw.strip()!r}",
                             path, i) from None
        if len(vals) not in (2, 3) or not all(np.isfinite(vals)):
            raise InputError(f"expected 'x_m,y_m' or 'x_m,y_m,floor' (2 or 3 finite numbers), got "
                             f"{raw.strip()!r}", path, i)
        if len(vals) == 3 and int(vals[2]) != level:
            continue
        p = np.array([vals[:2]])
        if not _allowed(b, level, p)[0]:
            raise InputError(f"candidate ({vals[0]:g}, {vals[1]:g}) m is outside the floor's outline "
                             "or in a room marked out of bounds", path, i)
        if len(f.segments_m) and segment_distance_m(p, f.segments_m[:, :4])[0] > ON_WALL_M:
            raise InputError(f"candidate ({vals[0]:g}, {vals[1]:g}) m is not on a wall (more than "
                             f"{ON_WALL_M:g} m from every wall; transmitters are wall-mounted)",
                             path, i)
        rows.append((vals[0], vals[1]))
    if not rows:
        raise InputError(f"no candidate on floor {level}", path)
    return np.array(rows, float)


def _num(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def new_transmitters(tx: Transmitters, xy_m: FloatArray, level: int, prefix: str = "NEW"
                     ) -> Transmitters:
    """Transmitters at ``xy_m`` with the existing ones' median parameters (module docstring)."""
    n = len(xy_m)

    def med(v: FloatArray, default: float) -> FloatArray:
        return np.full(n, float(np.median(v)) if len(v) else default)

    return Transmitters(tuple(f"{prefix}{i + 1:02d}" for i in range(n)), np.full(n, level, np.int64),
                        np.asarray(xy_m, float).reshape(-1, 2), med(tx.p0_dbm, -30.0),
                        med(tx.exponent, 3.0), med(tx.sigma_db, 4.0), med(tx.miss_prob, 0.0))


@dataclass(frozen=True)
class Placement:
    """The greedy result: chosen candidates in order, the objective before and after each."""

    objective: str
    receivers: str
    chosen_xy_m: FloatArray
    chosen_index: list[int]
    curve: list[float]  # objective with 0, 1, ... N added (the greedy's)
    added: Transmitters
    over: str = "floor"
    exchange: dict[str, Any] | None = None  # the exchange's swaps and final objective

    def to_dict(self) -> dict[str, Any]:
        gains = [self.curve[i] - self.curve[i + 1] for i in range(len(self.curve) - 1)]
        return {"objective": self.objective, "receivers": self.receivers, "over": self.over,
                "objective_curve": [round(v, 4) for v in self.curve],
                "gain_per_added": [round(v, 4) for v in gains],
                "exchange": self.exchange,
                "added": [{"id": i, "x_m": round(float(p[0]), 3), "y_m": round(float(p[1]), 3),
                           "candidate": c}
                          for i, p, c in zip(self.added.ids, self.chosen_xy_m, self.chosen_index,
                                             strict=True)]}


def objective_of(info: FloatArray, heard: FloatArray, objective: str, cell_m2: float) -> float:
    if objective == "uncovered":
        return float(np.sum(heard < 3.0) * cell_m2)
    v = trace_bound(info)
    return float(np.mean(v) if objective == "mean" else np.percentile(v, 90.0))


def objective_points(b: Building, level: int, over: str, resolution_m: float
                     ) -> tuple[FloatArray, FloatArray, float]:
    """The points an objective is taken over, their headings ``(N, H)`` and each point's weight
    in the ``uncovered`` objective: the walkable cells at every heading (cell area) or the epochs
    of the floor's walks at their heading (1 s)."""
    if over not in OVER:
        raise InputError(f"--over must be one of {list(OVER)}, got {over!r}")
    if over == "floor":
        xy = floor_grid(b, level, resolution_m).xy_walkable
        hd = np.tile(np.arange(HEADINGS) * (2 * np.pi / HEADINGS), (len(xy), 1))
        return xy, np.ascontiguousarray(hd), resolution_m ** 2
    walks = [w for w in b.walks if w.floor == level]
    if not walks:
        raise InputError(f"floor {level} has no walk to place along (--over walks needs the "
                         "building's walks: a scenario's paths; a venue has none)", b.source)
    xy = np.vstack([w.xy_m for w in walks])
    hd = np.concatenate([w.heading_rad for w in walks]).reshape(-1, 1)
    return np.ascontiguousarray(xy), np.ascontiguousarray(hd), 1.0


def greedy(b: Building, level: int, tx: Transmitters, rx: tuple[Receiver, ...],
           candidates_xy_m: FloatArray, n_add: int, objective: str = "mean",
           resolution_m: float = 1.0, over: str = "floor", exchange: bool = False) -> Placement:
    """Add ``n_add`` of the candidates one at a time, then optionally exchange (module
    docstring); the receiver set is the last of ``rx`` (both when two are given)."""
    if objective not in OBJECTIVES:
        raise InputError(f"objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    cand = np.ascontiguousarray(candidates_xy_m, float).reshape(-1, 2)
    if not isinstance(n_add, int | np.integer) or n_add < 1:
        raise InputError(f"--add must be a positive number of transmitters, got {n_add!r}")
    if n_add > len(cand):
        raise InputError(f"--add {n_add} is more than the {len(cand)} candidate positions")
    xy, hd, cell = objective_points(b, level, over, resolution_m)
    t = point_terms(b, level, xy, hd if over == "walks" else None, tx, rx)
    s = t["heard"].shape[1] - 1
    info = np.ascontiguousarray(t["info"][:, s])
    heard = np.ascontiguousarray(t["heard"][:, s])
    proto = new_transmitters(tx, cand[:1], level)
    c_wl = np.ascontiguousarray(wall_losses(b, level, xy, cand))
    off, sens, fade, body, az, miss = rx_arrays(rx)
    z, w = gh_nodes()
    obj_code = OBJECTIVES.index(objective)

    def scores(base_info: FloatArray, base_heard: FloatArray) -> FloatArray:
        return np.asarray(K.greedy_scores(
            xy[:, 0].copy(), xy[:, 1].copy(), hd, cand[:, 0].copy(), cand[:, 1].copy(), c_wl,
            float(proto.p0_dbm[0]), float(proto.exponent[0]), float(proto.sigma_db[0]),
            float(proto.miss_prob[0]), b.ref_distance_m, b.min_distance_m, b.height_m ** 2, off,
            sens, fade, body, az, miss, z, w, 1.0, s, np.ascontiguousarray(base_info),
            np.ascontiguousarray(base_heard), obj_code, CAP_M, cell))

    def terms_of(j: int) -> tuple[FloatArray, FloatArray]:
        one = new_transmitters(tx, cand[j:j + 1], level)
        add = point_terms(b, level, xy, hd if over == "walks" else None, one, rx,
                          wl=c_wl[:, j:j + 1])
        return add["info"][:, s], add["heard"][:, s]

    curve = [objective_of(info, heard, objective, cell)]
    free = np.ones(len(cand), bool)
    chosen: list[int] = []
    contrib: list[tuple[FloatArray, FloatArray]] = []
    for _ in range(n_add):
        sc = scores(info, heard)
        sc[~free] = np.inf
        j = int(np.argmin(sc))
        chosen.append(j)
        free[j] = False
        contrib.append(terms_of(j))
        info = info + contrib[-1][0]
        heard = heard + contrib[-1][1]
        curve.append(objective_of(info, heard, objective, cell))
    ex = None
    if exchange:
        ex = _exchange(chosen, contrib, free, info, heard, curve[-1], scores, terms_of,
                       lambda i_, h_: objective_of(i_, h_, objective, cell))
    added = new_transmitters(tx, cand[chosen], level)
    names = [r.name for r in rx]
    return Placement(objective, "+".join(names), cand[chosen], chosen, curve, added, over, ex)


def _exchange(chosen: list[int], contrib: list[tuple[FloatArray, FloatArray]],
              free: NDArray[np.bool_], info: FloatArray, heard: FloatArray, current: float,
              scores: Any, terms_of: Any, objective: Any) -> dict[str, Any]:
    """Swap chosen transmitters for free candidates while that lowers the objective (module
    docstring); ``chosen`` and ``contrib`` are updated in place."""
    start, swaps, passes = current, [], 0
    for passes in range(1, MAX_PASSES + 1):
        swapped = False
        for i in range(len(chosen)):
            base_i, base_h = info - contrib[i][0], heard - contrib[i][1]
            sc = scores(base_i, base_h)
            sc[~free] = np.inf
            j = int(np.argmin(sc))
            if not sc[j] < current - 1e-9:
                continue
            new = terms_of(j)
            info, heard = base_i + new[0], base_h + new[1]
            current = objective(info, heard)
            swaps.append({"pass": passes, "out": int(chosen[i]), "in": j,
                          "objective": round(current, 4)})
            free[chosen[i]], free[j] = True, False
            chosen[i], contrib[i] = j, new
            swapped = True
        if not swapped:
            break
    return {"objective_greedy": round(start, 4), "objective": round(current, 4),
            "gain": round(start - current, 4), "swaps": swaps, "passes": passes}
