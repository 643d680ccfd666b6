"""Leave-route-out study of the venue methods on the IPIN 2023 logfiles (issue 12, docs/real_venue.md).

For every route (all its repetitions together) a venue is built with ``pocketnav.venue.build_venue``
from the other routes only -- which itself chooses the filter's settings by an inner leave-route-out
over those routes -- and every logfile of the left-out route is tracked with every venue method and
scored like the competition. Nothing is chosen with the route being scored.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/venue_study.py --out OUT [--routes 21 23] [--workers 2]
        [--heading-noise-pairs] [--fix-sigmas 10 16 24 32 48] [--own-path-gates 0 3]

The folds run in parallel as tasks of the batch engine (``pocketnav.batch.Engine``, docs/batch.md).

writes ``OUT/venue_study.json`` (per trial, per route and pooled statistics, the settings each fold
chose, version, commit and the SHA-256 of every input) and ``OUT/venue_study_tables.md``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.csvio import atomic_write_text
from pocketnav.datasets import ipin2023
from pocketnav.metrics import competition_score, landmark_errors
from pocketnav.validate import code_revision
from pocketnav.venue import METHODS, build_venue, prepare, track_walk
from pocketnav.venue.build import HEADING_NOISE_MEASURED, BuildGrid
from pocketnav.venue.io import documented_beacons
from pocketnav.venue.walkable_learn import attach_walkable

ROUTE = re.compile(r"TrainingTrial(\d+)_")
STAIRS = ("51", "52")


def route_of(name: str) -> str:
    m = ROUTE.search(name)
    if m is None:
        raise ValueError(f"{name}: not an IPIN 2023 training trial name")
    return m.group(1)


def _stats(errs: list[dict[str, Any]]) -> dict[str, Any]:
    sc = competition_score(errs)
    return {k: sc[k] for k in ("p75_m", "cep50_m", "cep95_m", "floor_hit", "n_points")}


def _heading(c: dict[str, Any]) -> str:
    """A fold's step heading: the yaw, its blend (time constant) or the gyro (bias threshold)."""
    if c.get("heading_gyro_dps"):
        return f"gyro, {c['heading_gyro_dps']:g} deg/s"
    return f"yaw + gyro blend {c['heading_tau_s']:g} s" if c.get("heading_tau_s") else "yaw"


def fold(r: str, names: list[str], walks: dict[str, Any], frame: Any,
         documented: dict[str, Any], grid: BuildGrid = BuildGrid()) -> dict[str, Any]:
    """One fold: a venue from every route but ``r``, then ``r``'s walks tracked and scored."""
    t = time.perf_counter()
    train = [w for n, w in walks.items() if route_of(n) != r]
    v = build_venue(train, frame, documented, grid=grid)
    attach_walkable(v, train)  # the pf method's corridor width and stairs: these routes only
    info = {"chosen": v.cv.get("chosen"), "best": v.cv.get("best"),
            "standard_error_m": v.cv.get("standard_error_m"), "weinberg_k": v.weinberg_k,
            "per_device": v.per_device,
            "heading_offset_deg": float(np.degrees(v.heading_offset_rad)),
            "heading_tau_s": v.heading_tau_s, "heading_gyro_dps": v.heading_gyro_dps,
            "heading_stage": {k: v.cv.get("heading", {}).get(k)
                              for k in ("chosen", "best", "standard_error_m")},
            "levels_hpa": {str(k): x for k, x in v.levels_hpa.items()},
            "build_s": round(time.perf_counter() - t, 1)}
    trials: dict[str, Any] = {}
    errs: dict[str, list[dict[str, Any]]] = {}
    for n in names:
        w = walks[n]
        lm = w.landmarks
        assert lm is not None
        trials[n] = {"route": r, "methods": {}, "notes": list(w.notes)}
        for m in METHODS:
            tr = track_walk(w, v, m)
            e = landmark_errors(tr.t_s, tr.xy_m, tr.extra["floor"], lm.t_s,
                                np.column_stack([lm.x_m, lm.y_m]), w.landmarks_floor, skip=1)
            errs.setdefault(m, []).append(e)
            trials[n]["methods"][m] = _stats([e])
    return {"fold": info, "trials": trials, "errs": errs, "n_train": len(train)}


def run(root: Path, routes: Sequence[str] | None = None, log: Any = None,
        workers: int = 2, grid: BuildGrid = BuildGrid()) -> dict[str, Any]:
    """The study; the folds run as tasks of the batch engine (``workers`` LocalCluster
    processes; the prepared walks are sent to each worker once)."""
    from pocketnav.batch import Engine, Failed

    infos = [i for i in ipin2023.discover(root) if ROUTE.search(i.trial_id)]
    if routes:
        infos = [i for i in infos if route_of(i.trial_id) in set(routes)]
    sessions = {i.trial_id: ipin2023.load(i) for i in infos}
    walks = {n: prepare(s) for n, s in sessions.items()}
    documented: dict[str, Any] = {}
    for s in sessions.values():
        documented.update(documented_beacons(s))
    frame = ipin2023.site_frame(root)
    by_route: dict[str, list[str]] = {}
    for n in walks:
        by_route.setdefault(route_of(n), []).append(n)
    done: dict[str, dict[str, Any]] = {}
    with Engine("local", workers) as eng:
        [shared] = eng.client.scatter([walks], broadcast=True)
        thunks = (lambda r=r, names=names: eng.submit(fold, r, names, shared, frame, documented,
                                                      grid, key=f"fold/{r}")
                  for r, names in sorted(by_route.items()))
        for key, res in eng.results(thunks):
            r = key.split("/", 1)[1]
            if isinstance(res, Failed):
                raise RuntimeError(f"route {r}: {res.reason}")
            done[r] = res
            if log:
                log(f"route {r}: venue from {res['n_train']} walks in {res['fold']['build_s']} s, "
                    f"chosen {res['fold']['chosen']}")
    trials: dict[str, Any] = {}
    folds: dict[str, Any] = {}
    errs: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for r in sorted(by_route):  # the serial loop's order, whatever order the folds finished in
        folds[r] = done[r]["fold"]
        trials.update(done[r]["trials"])
        errs[r] = done[r]["errs"]
    per_route = {r: {m: _stats(e) for m, e in d.items()} for r, d in errs.items()}
    pooled = {m: _stats([e for d in errs.values() for e in d[m]]) for m in METHODS}
    stairs = {m: _stats([e for r, d in errs.items() if r in STAIRS for e in d[m]])
              for m in METHODS} if any(r in STAIRS for r in errs) else None
    return {"trials": trials, "per_route": per_route, "pooled": pooled, "stairs": stairs,
            "folds": folds, "methods": list(METHODS),
            "inputs": {n: hashlib.sha256(i.path.read_bytes()).hexdigest()
                       for n, i in zip(sessions, infos, strict=True)}}


def win_share(res: dict[str, Any], better: str, than: str, by: float = 0.0) -> float | None:
    """Share of trials where ``better``'s p75 is at least ``by`` (fraction) below ``than``'s."""
    pairs = [(t["methods"][better]["p75_m"], t["methods"][than]["p75_m"])
             for t in res["trials"].values()]
    pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
    return float(np.mean([a <= (1.0 - by) * b for a, b in pairs])) if pairs else None


def _f(v: Any, pct: bool = False) -> str:
    if v is None:
        return "-"
    return f"{100 * v:.0f} %" if pct else f"{v:.2f}"


def _noise(chosen: dict[str, Any]) -> str:
    """A fold's heading noise pair, "bias / building-direction sigma" (the filter's default
    0.5 / 5 for a JSON written before the pair was chosen)."""
    b, h = chosen.get("heading_noise_deg") or (0.5, 5.0)
    return f"{b:g} / {h:g}"


def markdown(res: dict[str, Any]) -> str:
    ms = res["methods"]
    lines = ["| route | " + " | ".join(f"{m} p75 (m)" for m in ms) + " | fused floor hit |",
             "|---|" + "---|" * (len(ms) + 1)]
    for r, d in sorted(res["per_route"].items()):
        lines.append(f"| {r} | " + " | ".join(_f(d[m]["p75_m"]) for m in ms) + " | "
                     + _f(d["fused"]["floor_hit"], True) + " |")
    for label, d in (("**pooled**", res["pooled"]), ("stair walks (51, 52)", res["stairs"])):
        if d:
            lines.append(f"| {label} | " + " | ".join(_f(d[m]["p75_m"]) for m in ms) + " | "
                         + _f(d["fused"]["floor_hit"], True) + " |")
    lines += ["", "| method | p75 (m) | CEP50 (m) | CEP95 (m) | floor hit | landmarks |",
              "|---|---|---|---|---|---|"]
    for m in ms:
        s = res["pooled"][m]
        lines.append(f"| {m} | {_f(s['p75_m'])} | {_f(s['cep50_m'])} | {_f(s['cep95_m'])} | "
                     f"{_f(s['floor_hit'], True)} | {s['n_points']} |")
    lines += ["", "| left-out route | windows (s) | k | fix sigma (m) | building-direction gate "
              "(deg) | corridor gate (m) | own-path gate (m) | K per phone | inner p75 (m) | inner best p75 (m) +- SE | K | "
              "heading offset (deg) | step heading | heading noise (deg) |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r, f in sorted(res["folds"].items()):
        c = f["chosen"] or {}
        win = ", ".join(f"{k} {v:g}" for k, v in sorted((c.get("windows_s") or {}).items()))
        lines.append(f"| {r} | {win} | {c.get('k')} | "
                     f"{c.get('fix_sigma_m') if c.get('fix_sigma_m') is not None else 'off'} | "
                     f"{c.get('hde_gate_deg'):g} | {c.get('corridor_gate_m', 0.0):g} | "
                     f"{c.get('own_path_gate_m', 0.0):g} | "
                     f"{'yes' if c.get('per_device_k') else 'no'} | "
                     f"{_f(c.get('p75_m'))} | {_f((f.get('best') or {}).get('p75_m'))} +- "
                     f"{_f(f.get('standard_error_m'))} | {f['weinberg_k']:.3f} | "
                     f"{f['heading_offset_deg']:.1f} | "
                     f"{_heading(c)} | "
                     f"{_noise(c)} |")
    lines += ["", "Trials where fused's p75 is >= 25 % below: "
              f"pdr {_f(win_share(res, 'fused', 'pdr', 0.25), True)}, "
              f"knn {_f(win_share(res, 'fused', 'knn', 0.25), True)}; "
              "at or below at all: "
              f"pdr {_f(win_share(res, 'fused', 'pdr'), True)}, "
              f"knn {_f(win_share(res, 'fused', 'knn'), True)}."]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--routes", nargs="*")
    ap.add_argument("--workers", type=int, default=2, help="batch engine worker processes")
    ap.add_argument("--tables-from", type=Path, help="only regenerate the tables of a JSON")
    ap.add_argument("--heading-noise-pairs", action="store_true",
                    help="let every fold's venue build choose the heading noise pair from "
                         "pocketnav.venue.build.HEADING_NOISE_MEASURED (default: the filter's)")
    ap.add_argument("--fix-sigmas", type=float, nargs="+", metavar="M",
                    help="the radio fix sigmas every fold's venue build chooses from, m, besides "
                         "no radio (default: BuildGrid's)")
    ap.add_argument("--own-path-gates", type=float, nargs="+", metavar="M",
                    help="the own-path gates offered, m, 0 = off (default: BuildGrid's)")
    a = ap.parse_args(argv)
    if a.tables_from is not None:
        md = markdown(json.loads(a.tables_from.read_text(encoding="utf-8")))
        a.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(a.out / "venue_study_tables.md", md)
        print(md)
        return 0
    grid = BuildGrid(heading_noise_deg=HEADING_NOISE_MEASURED) if a.heading_noise_pairs \
        else BuildGrid()
    if a.fix_sigmas:
        grid = replace(grid, fix_sigma_m=(*map(float, a.fix_sigmas), float("inf")))
    if a.own_path_gates:
        grid = replace(grid, own_path_gate_m=tuple(map(float, a.own_path_gates)))
    res = run(a.data, a.routes, log=lambda s: print(s, file=sys.stderr, flush=True),
              workers=a.workers, grid=grid)
    commit = code_revision()["git_commit"]
    res.update({"version": __version__, "commit": commit, "data": str(a.data),
                "routes": a.routes, "grid": grid.to_dict()})
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "venue_study.json").write_text(json.dumps(res, indent=1) + "\n", encoding="utf-8")
    md = markdown(res)
    (a.out / "venue_study_tables.md").write_text(md, encoding="utf-8")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
