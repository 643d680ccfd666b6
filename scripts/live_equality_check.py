"""Streamed against batch on real logfiles (issue 14): each IPIN 2023 logfile fed to the live
tracker in batches of ``--batch-s`` seconds, every final event compared with the batch track of
the same venue (its kinds exactly, its positions: the largest difference over all batches).

    .venv/bin/python scripts/live_equality_check.py --venue VENUE.json [--gyro-dps 0.5]
        [--batch-s 2] TRIAL...     # e.g. 01_repetition01 26_repetition03

``--gyro-dps`` sets the venue's gyro step heading (0: the venue's own heading). Prints one line
per logfile and method; exit code 1 when an event's kind differs or a position by more than
1e-9 m.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from pocketnav.live import Tracker
from pocketnav.service.replay import logfile_batches
from pocketnav.venue.io import read_recording, site
from pocketnav.venue.model import Venue
from pocketnav.venue.track import track_events
from pocketnav.venue.walk import prepare


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--venue", type=Path, required=True)
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    ap.add_argument("--gyro-dps", type=float, default=0.5)
    ap.add_argument("--batch-s", type=float, default=2.0)
    ap.add_argument("trials", nargs="+")
    a = ap.parse_args(argv)
    v = Venue.load(a.venue)
    if a.gyro_dps > 0:
        v = replace(v, heading_gyro_dps=a.gyro_dps)
    bad = False
    for name in a.trials:
        log = a.data / "logfiles" / f"IPIN2023_T3_TrainingTrial{name}.txt"
        _, locs, _ = site([log])
        walk = prepare(read_recording(log, v.frame, locs))
        for method in ("pdr-hde", "fused"):
            ref = track_events(walk, v, method)
            tr = Tracker(v, method, ble_locations=locs, name=log.stem)
            worst, n_final, kinds_ok = 0.0, 0, True
            for _, text in logfile_batches(log, a.batch_s):
                tr.feed_lines(text)
                if tr.status != "tracking":
                    continue
                ev = tr.events()
                n = int(np.sum(ev["t_s"] <= ev["final_until_s"]))
                kinds_ok &= bool(np.array_equal(ev["kind"][:n], ref["kind"][:n]))
                if n and kinds_ok:
                    worst = max(worst, float(np.abs(ev["xy_m"][:n] - ref["xy_m"][:n]).max()))
                n_final = n
            bad |= not kinds_ok or worst > 1e-9
            print(f"{name} {method}: {n_final} of {len(ref['t_s'])} events final, kinds "
                  f"{'equal' if kinds_ok else 'DIFFER'}, largest position difference {worst:.2e} m")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
