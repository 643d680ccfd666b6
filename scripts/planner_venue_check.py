"""The planner checked against the real venue (docs/planner.md, "Checked against the real venue").

Leave-route-out as in scripts/venue_study.py: for every route of the IPIN 2023 logfiles a venue is
built from the other routes only, the left-out route's logfiles are tracked with the venue
methods and scored at each landmark; the planner's one-epoch position bound of that fold's venue
(its learnt transmitters, :func:`pocketnav.plan.building.from_venue`) is computed at the same
landmark. The Spearman rank correlation over the pooled landmarks says whether the bound ranks the
hard places right, for the best causal method (lowest pooled p75) and for radio-only WLS.

    OMP_NUM_THREADS=1 python scripts/planner_venue_check.py --data ../shared/data/ipin2023 --out planner-venue.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

sys.path.insert(0, str(Path(__file__).resolve().parent))

from venue_study import ROUTE, route_of  # noqa: E402

from pocketnav import __version__  # noqa: E402
from pocketnav.datasets import ipin2023  # noqa: E402
from pocketnav.errors import InputError  # noqa: E402
from pocketnav.metrics import competition_score, landmark_errors  # noqa: E402
from pocketnav.plan.bounds import point_terms, trace_bound  # noqa: E402
from pocketnav.plan.building import from_venue  # noqa: E402
from pocketnav.venue import build_venue, prepare, track_walk  # noqa: E402
from pocketnav.venue.io import documented_beacons  # noqa: E402
from pocketnav.venue.track import CAUSAL  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    ap.add_argument("--out", type=Path, default=Path("planner-venue.json"))
    a = ap.parse_args()
    t0 = time.perf_counter()
    infos = [i for i in ipin2023.discover(a.data) if ROUTE.search(i.trial_id)]
    sessions = {i.trial_id: ipin2023.load(i) for i in infos}
    walks = {n: prepare(s) for n, s in sessions.items()}
    documented: dict[str, Any] = {}
    for s in sessions.values():
        documented.update(documented_beacons(s))
    frame = ipin2023.site_frame(a.data)
    by_route: dict[str, list[str]] = {}
    for n in walks:
        by_route.setdefault(route_of(n), []).append(n)
    rows: list[dict[str, Any]] = []
    errs: dict[str, list[dict[str, Any]]] = {}
    for r, names in sorted(by_route.items()):
        v = build_venue([w for n, w in walks.items() if route_of(n) != r], frame, documented)
        try:
            b = from_venue(v, f"fold-{r}")
        except InputError:
            b = None
        print(f"route {r}: {len(v.transmitters)} transmitters", flush=True)
        for n in names:
            w = walks[n]
            lm = w.landmarks
            xy = np.column_stack([lm.x_m, lm.y_m])
            fl = np.asarray(w.landmarks_floor)
            bound = np.full(len(xy), np.nan)
            if b is not None:
                for f in b.floors:
                    on = np.flatnonzero(fl == f.level)
                    if len(on):
                        t = point_terms(b, f.level, xy[on], None, b.transmitters, b.receivers)
                        bound[on] = trace_bound(t["info"][:, 0], cap=np.inf)
            per: dict[str, Any] = {}
            for m in CAUSAL:
                tr = track_walk(w, v, m)
                e = landmark_errors(tr.t_s, tr.xy_m, tr.extra["floor"], lm.t_s, xy, fl, skip=1)
                errs.setdefault(m, []).append(e)
                per[m] = e["horizontal_m"]
            for i in range(1, len(xy)):
                rows.append({"trial": n, "route": r, "floor": int(fl[i]), "x_m": float(xy[i, 0]),
                             "y_m": float(xy[i, 1]), "bound_m": float(bound[i]),
                             **{m: float(per[m][i - 1]) for m in CAUSAL}})
    pooled = {m: competition_score(e)["p75_m"] for m, e in errs.items()}
    best = min(pooled, key=lambda m: pooled[m])
    out: dict[str, Any] = {"version": __version__, "config": {"data": str(a.data)},
                           "pooled_p75_m": pooled, "best_causal": best, "landmarks": rows}
    bnd = np.array([r["bound_m"] for r in rows])
    for m in dict.fromkeys([best, "wls"]):
        e = np.array([r[m] for r in rows])
        ok = np.isfinite(bnd) & np.isfinite(e)
        out[f"spearman_{m}"] = float(spearmanr(bnd[ok], e[ok]).statistic)
        out[f"n_{m}"] = int(ok.sum())
        print(m, "landmarks", int(ok.sum()), "spearman", round(out[f"spearman_{m}"], 3),
              "median bound", round(float(np.median(bnd[ok])), 2), "median error",
              round(float(np.median(e[ok])), 2))
    out["elapsed_s"] = round(time.perf_counter() - t0, 1)
    a.out.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {a.out} ({out['elapsed_s']} s)")


if __name__ == "__main__":
    main()
