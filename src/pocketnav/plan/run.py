"""The ``pocketnav plan`` command: read a building, map it, optionally place N more transmitters,
write ``plan.json``, ``maps_floor<L>.npz`` and ``figures/`` (atomically, never over a user's
folder)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.csvio import atomic_dir
from pocketnav.errors import InputError
from pocketnav.outputs import check_output_dir
from pocketnav.plan.bounds import CAP_M, HEADINGS, floor_maps, walk_bound
from pocketnav.plan.building import Building, from_scenario, from_venue
from pocketnav.plan.placement import OBJECTIVES, OVER, greedy, grid_candidates, read_candidates


def load_building(target: str | Path, out_of_bounds: tuple[tuple[float, float, float, float], ...] = ()
                  ) -> Building:
    """A scenario TOML (or ``replica``) or a venue JSON file."""
    from pocketnav.sim import REPLICA, load_scenario

    p = REPLICA if str(target) == "replica" else Path(target)
    if not p.is_file():
        raise InputError("no such scenario or venue file (give a scenario .toml, a venue .json or "
                         "'replica')", p)
    if p.suffix.lower() == ".json":
        from pocketnav.venue.model import Venue

        return from_venue(Venue.load(p), p, out_of_bounds)
    return from_scenario(load_scenario(p), out_of_bounds)


def parse_rect(text: str) -> tuple[float, float, float, float]:
    try:
        v = [float(s) for s in text.split(",")]
    except ValueError:
        v = []
    if len(v) != 4 or not (v[0] < v[2] and v[1] < v[3]):
        raise InputError(f"--out-of-bounds expects 'x0,y0,x1,y1' with x0 < x1 and y0 < y1, got {text!r}")
    return v[0], v[1], v[2], v[3]


def run_plan(target: str | Path, out: str | Path, receivers: tuple[str, ...] = ("phone",),
             resolution_m: float = 1.0, add: int = 0, candidates: str = "grid",
             objective: str = "mean", spacing_m: float = 2.0, floor: int | None = None,
             out_of_bounds: tuple[tuple[float, float, float, float], ...] = (),
             figures: bool = True, force: bool = False, over: str = "floor",
             exchange: bool = False) -> dict[str, Any]:
    """Run the planner (module docstring); returns ``plan.json``'s dict."""
    if objective not in OBJECTIVES:
        raise InputError(f"--objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    if over not in OVER:
        raise InputError(f"--over must be one of {list(OVER)}, got {over!r}")
    inputs = [target if str(target) != "replica" else None,
              None if candidates == "grid" else candidates]
    out = check_output_dir(out, inputs, force)
    b = load_building(target, out_of_bounds)
    rx = b.receiver_set(tuple(receivers))
    levels = [f.level for f in b.floors]
    tx = b.transmitters
    placement = None
    if add:
        level = levels[0] if floor is None else int(floor)
        b.floor(level)
        cand = grid_candidates(b, level, spacing_m) if candidates == "grid" else \
            read_candidates(candidates, b, level)
        placement = greedy(b, level, tx, rx, cand, add, objective, resolution_m, over, exchange)
        tx = tx.plus(placement.added)
    result: dict[str, Any] = {
        "format": "pocketnav-deployment-plan", "version": __version__,
        "config": {"receivers": list(receivers), "resolution_m": resolution_m, "add": add,
                   "candidates": str(candidates), "objective": objective, "spacing_m": spacing_m,
                   "floor": floor, "out_of_bounds": [list(r) for r in out_of_bounds],
                   "over": over, "exchange": exchange,
                   "headings": HEADINGS, "cap_m": CAP_M},
        "inputs": {"building": b.source, "kind": b.kind, "sha256": b.sha256, "used": list(b.used)},
        "transmitters": tx.to_dict(), "floors": {}, "walks": {},
        "placement": None if placement is None else placement.to_dict()}
    maps = {}
    for lv in levels:
        m = floor_maps(b, lv, tx, rx, resolution_m)
        maps[lv] = m
        last = len(m.sets) - 1
        w = m.grid.walkable
        result["floors"][str(lv)] = {
            "sets": m.sets, "walkable_m2": float(w.sum() * resolution_m ** 2),
            "per_set": {name: {
                "mean_heard": _r(np.nanmean(m.heard[s])), "ge3_share": _r(np.nanmean(m.p3[s])),
                "crlb_mean_m": _r(np.nanmean(m.crlb_m[s])),
                "crlb_p90_m": _r(np.nanpercentile(m.crlb_m[s], 90)),
                "gdop_median": _r(np.nanmedian(m.gdop[s])),
                "uncovered_m2": _r(float(np.sum(m.heard[s][w] < 3.0)) * resolution_m ** 2)}
                for s, name in enumerate(m.sets)},
            "objective_set": m.sets[last]}
    for wk in b.walks:
        result["walks"][wk.name] = walk_bound(b, wk, tx, rx).summary()
    with atomic_dir(out, overwrite=True) as tmp:
        for lv, m in maps.items():
            np.savez_compressed(tmp / f"maps_floor{lv}.npz", x_m=m.grid.x_m, y_m=m.grid.y_m,
                                walkable=m.grid.walkable, sets=np.array(m.sets), heard=m.heard,
                                ge3=m.p3, crlb_m=m.crlb_m, gdop=m.gdop, ranging_m=m.ranging_m)
        if figures:
            from pocketnav.plan.figures import plot_floor

            (tmp / "figures").mkdir()
            for lv, m in maps.items():
                plot_floor(tmp / "figures" / f"floor{lv}.png", b, m, tx, placement)
        (tmp / "plan.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return result


def _r(v: float) -> float | None:
    return round(float(v), 4) if np.isfinite(v) else None
