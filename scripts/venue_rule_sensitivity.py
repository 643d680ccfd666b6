"""The leave-route-out study's ``fused`` under another part count of the one-standard-error rule
(issue 12, docs/real_venue.md "What issue 12 still lacks"): the per-phone step-length constant
counted as a level, not an optional part, as the step heading's source is. A sensitivity, not
the rule the venue build uses.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/venue_rule_sensitivity.py [--data DIR]

The folds are ``venue_study.fold`` run serially in this process (``pocketnav.venue.select.n_parts``
replaced here); prints each fold's choice, the pooled ``fused`` and ``pdr`` p75 and the share of
trials where ``fused`` is >= 25 % below ``pdr``. About 5 minutes.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from venue_study import ROUTE, fold, route_of, win_share

import pocketnav.venue.select as select
from pocketnav.datasets import ipin2023
from pocketnav.metrics import competition_score
from pocketnav.venue import prepare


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
    res: dict[str, dict] = {"trials": {}}
    errs: dict[str, list] = {"fused": [], "pdr": []}
    for r, names in sorted(by.items()):
        f = fold(r, names, walks, frame, {})
        c = f["fold"]["chosen"]
        res["trials"].update(f["trials"])
        for m in errs:
            errs[m] += f["errs"][m]
        print(f"route {r}: K per phone {c['per_device_k']}, own path {c['own_path_gate_m']:g} m, "
              f"fix sigma {c['fix_sigma_m']}, fused p75 "
              f"{competition_score(f['errs']['fused'])['p75_m']:.2f} m", flush=True)
    share = win_share(res, "fused", "pdr", 0.25)
    print(f"pooled: fused {competition_score(errs['fused'])['p75_m']:.3f} m, pdr "
          f"{competition_score(errs['pdr'])['p75_m']:.3f} m; fused >= 25 % below pdr on "
          f"{share:.0%} of {len(res['trials'])} trials")
    select.n_parts = plain
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
