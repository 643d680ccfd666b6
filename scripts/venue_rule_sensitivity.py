"""The leave-route-out study's ``fused`` under another part count of the one-standard-error rule
(issue 12, docs/real_venue.md "What issue 12 still lacks"): the per-phone step-length constant
counted as a level, not an optional part, as the step heading's source is. A sensitivity, not
the rule the venue build uses.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/venue_rule_sensitivity.py [--data DIR]

The folds run serially in this process (``pocketnav.venue.select.n_parts`` replaced here), each
route tracked with a venue of the other routes; prints each fold's choice, the pooled ``fused``
and ``pdr`` p75 and the trials where ``fused`` is >= 25 % below ``pdr``. About 5 minutes.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from venue_study import ROUTE, route_of

import pocketnav.venue.select as select
from pocketnav.datasets import ipin2023
from pocketnav.metrics import competition_score, landmark_errors
from pocketnav.venue import prepare
from pocketnav.venue.build import build_venue
from pocketnav.venue.track import track_walk


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    a = ap.parse_args(argv)
    plain = select.n_parts
    select.n_parts = lambda s: plain(s) - int(bool(s["per_device_k"]))  # type: ignore[assignment]
    infos = [i for i in ipin2023.discover(a.data) if ROUTE.search(i.trial_id)]
    walks = {i.trial_id: prepare(ipin2023.load(i)) for i in infos}
    frame = ipin2023.site_frame(a.data)
    by: dict[str, list[str]] = {}
    for n in walks:
        by.setdefault(route_of(n), []).append(n)
    pooled: dict[str, list[dict[str, Any]]] = {"fused": [], "pdr": []}
    below = 0
    for r, names in sorted(by.items()):
        v = build_venue([w for n, w in walks.items() if route_of(n) != r], frame, {})
        c = v.cv["chosen"]
        fused = []
        for n in names:
            w = walks[n]
            lm = w.landmarks
            assert lm is not None
            p75 = {}
            for m in ("fused", "pdr"):
                tr = track_walk(w, v, m)
                e = landmark_errors(tr.t_s, tr.xy_m, tr.extra["floor"], lm.t_s,
                                    np.column_stack([lm.x_m, lm.y_m]), w.landmarks_floor, skip=1)
                pooled[m].append(e)
                p75[m] = competition_score([e])["p75_m"]
                if m == "fused":
                    fused.append(e)
            below += p75["fused"] <= 0.75 * p75["pdr"]
        print(f"route {r}: K per phone {c['per_device_k']}, own path {c['own_path_gate_m']:g} m, "
              f"fix sigma {c['fix_sigma_m']}, fused p75 {competition_score(fused)['p75_m']:.2f} m",
              flush=True)
    print(f"pooled: fused {competition_score(pooled['fused'])['p75_m']:.3f} m, pdr "
          f"{competition_score(pooled['pdr'])['p75_m']:.3f} m; fused >= 25 % below pdr on "
          f"{below} of {len(walks)} trials")
    select.n_parts = plain
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
