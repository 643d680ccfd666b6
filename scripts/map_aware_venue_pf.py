"""Leave-route-out of the venue ``pf`` method beside ``pdr-hde`` and ``fused`` on the IPIN 2023
logfiles (issue 19, docs/map_aware.md), without re-running the fused filter's settings search.

``scripts/venue_study.py`` builds every fold's venue with :func:`pocketnav.venue.build_venue`,
whose leave-route-out over the fold's routes chooses the fused filter's settings from a grid of
about 200; that search is most of the study's time. Given a ``venue_study.json`` of that study
(``--settings-from``), each fold's venue here is built from the same routes with the grid cut to
the one setting that fold chose (the same venue, checked: ``pdr-hde`` and ``fused`` must score
what the study's JSON says for every route), then :func:`pocketnav.venue.walkable_learn.attach_walkable`
learns the corridors' width, stairs and the weight share off them (``off_walkable_p``, its own
leave-route-out over the fold's routes) and the left-out route's walks are tracked and scored.
Nothing is chosen with the route being scored.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/map_aware_venue_pf.py \\
        --settings-from STUDY/venue_study.json --out OUT [--routes 01 21] [--workers 2]

writes ``OUT/map_aware_venue_pf.json`` (per route and pooled p75, each fold's chosen share and its
cross-validation scores, version, commit, inputs' SHA-256) and prints the table.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.csvio import file_sha256
from pocketnav.datasets import ipin2023
from pocketnav.metrics import competition_score, landmark_errors
from pocketnav.validate import code_revision
from pocketnav.venue import build_venue, prepare, track_walk
from pocketnav.venue.build import BuildGrid
from pocketnav.venue.io import documented_beacons
from pocketnav.venue.walkable_learn import attach_walkable

sys.path.insert(0, str(Path(__file__).resolve().parent))
from venue_study import ROUTE, route_of  # noqa: E402

METHODS = ("pdr-hde", "fused", "pf")
_W: dict[str, Any] = {}


def grid_of(chosen: dict[str, Any]) -> BuildGrid:
    """The one-setting grid of a fold's chosen settings (``venue_study.json`` ``folds``)."""
    inf = float("inf")
    return BuildGrid(windows=(tuple(chosen["windows_s"].items()),), k=(int(chosen["k"]),),
                     fix_sigma_m=(inf if chosen["fix_sigma_m"] is None else chosen["fix_sigma_m"],),
                     hde_gate_deg=(chosen["hde_gate_deg"],),
                     corridor_gate_m=(chosen["corridor_gate_m"],),
                     per_device_k=(bool(chosen["per_device_k"]),),
                     knn_radius_m=(inf if chosen["knn_radius_m"] is None else
                                   chosen["knn_radius_m"],))


def _init(root: str) -> None:
    infos = [i for i in ipin2023.discover(Path(root)) if ROUTE.search(i.trial_id)]
    sessions = {i.trial_id: ipin2023.load(i) for i in infos}
    _W["walks"] = {n: prepare(s) for n, s in sessions.items()}
    _W["frame"] = ipin2023.site_frame(Path(root))
    doc: dict[str, Any] = {}
    for s in sessions.values():
        doc.update(documented_beacons(s))
    _W["documented"] = doc


def fold(r: str, chosen: dict[str, Any]) -> dict[str, Any]:
    t = time.perf_counter()
    walks = _W["walks"]
    train = [w for n, w in walks.items() if route_of(n) != r]
    v = build_venue(train, _W["frame"], _W["documented"], grid=grid_of(chosen))
    info = attach_walkable(v, train)
    errs: dict[str, list[dict[str, Any]]] = {m: [] for m in METHODS}
    for n, w in walks.items():
        if route_of(n) != r:
            continue
        lm = w.landmarks
        for m in METHODS:
            tr = track_walk(w, v, m)
            errs[m].append(landmark_errors(tr.t_s, tr.xy_m, tr.extra["floor"], lm.t_s,
                                           np.column_stack([lm.x_m, lm.y_m]), w.landmarks_floor,
                                           skip=1))
    return {"errs": errs, "walkable": {k: info[k] for k in ("width_m", "off_walkable_p", "cv")},
            "s": round(time.perf_counter() - t, 1)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    ap.add_argument("--settings-from", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--routes", nargs="*")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    study = json.loads(a.settings_from.read_text(encoding="utf-8"))
    routes = sorted(a.routes or study["folds"])
    got: dict[str, Any] = {}
    with ProcessPoolExecutor(a.workers, initializer=_init,
                             initargs=(str(a.data),)) as ex:
        futs = {r: ex.submit(fold, r, study["folds"][r]["chosen"]) for r in routes}
        for r in routes:
            got[r] = futs[r].result()
            print(f"route {r}: {got[r]['s']} s, off_walkable_p {got[r]['walkable']['off_walkable_p']}",
                  file=sys.stderr, flush=True)
    per_route = {r: {m: competition_score(g["errs"][m])["p75_m"] for m in METHODS}
                 for r, g in got.items()}
    pooled = {m: competition_score([e for g in got.values() for e in g["errs"][m]])["p75_m"]
              for m in METHODS}
    check = {r: {m: [per_route[r][m], study["per_route"][r][m]["p75_m"]] for m in ("pdr-hde",
                                                                               "fused")}
             for r in routes}
    same = all(abs(x - y) < 1e-9 for c in check.values() for x, y in c.values())
    commit = code_revision()["git_commit"]
    doc = {"version": __version__, "commit": commit, "data": str(a.data),
           "settings_from": {"file": str(a.settings_from),
                             "sha256": file_sha256(a.settings_from)},
           "routes": routes, "per_route": per_route, "pooled": pooled,
           "walkable": {r: g["walkable"] for r, g in got.items()},
           "same_venue_as_study": same, "check_vs_study": check,
           "inputs": {i.trial_id: file_sha256(i.path) for i in ipin2023.discover(a.data)
                      if ROUTE.search(i.trial_id)}}
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "map_aware_venue_pf.json").write_text(json.dumps(doc, indent=1) + "\n",
                                                    encoding="utf-8")
    lines = ["| route | pdr-hde p75 (m) | fused p75 (m) | pf p75 (m) | off_walkable_p | width (m) |",
             "|---|---|---|---|---|---|"]
    for r in routes:
        p = per_route[r]
        lines.append(f"| {r} | {p['pdr-hde']:.2f} | {p['fused']:.2f} | {p['pf']:.2f} | "
                     f"{got[r]['walkable']['off_walkable_p']:g} | "
                     f"{got[r]['walkable']['width_m']:.2f} |")
    lines.append(f"| **pooled** | {pooled['pdr-hde']:.2f} | {pooled['fused']:.2f} | "
                 f"{pooled['pf']:.2f} | | |")
    print("\n".join(lines))
    print("same venues as the study (pdr-hde and fused per route):", same)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
