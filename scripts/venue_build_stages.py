"""Where ``venue build`` spends its time: the thread CPU seconds of each stage (exclusive of the
stages inside it) of one build, and the venue file's SHA-256 (to compare two checkouts' bytes).

    PYTHONPATH=src OMP_NUM_THREADS=1 .venv/bin/python scripts/venue_build_stages.py \\
        [--data ../shared/data/ipin2023/logfiles] [--out venue.json]

Each stage is a function wrapped for the run (its module's name for it replaced): reading the
logfiles, preparing each walk, the folds' venues, the fingerprint maps, the leave-route-out's
kNN fixes, EKF runs and scoring (``pocketnav.venue.crossval`` where it exists, else the loops of
``pocketnav.venue.build``, so that the script also measures checkouts from before it), the
transmitter fits, the walkable space's leave-route-out. Thread time does not count the time the
process waited for a core, so two checkouts compare on a loaded machine (their wall times do
not). The first run of a checkout also compiles its numba kernels (cache=True: the later runs
load them): run twice and read the second.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

EXCLUSIVE: dict[str, float] = defaultdict(float)
CALLS: dict[str, int] = defaultdict(int)
_STACK: list[float] = []

STAGES = [
    ("pocketnav.venue.commands", "read_recordings", "read the logfiles"),
    ("pocketnav.venue.commands", "prepare", "prepare each walk"),
    ("pocketnav.venue.commands", "file_sha256", "hash the inputs"),
    ("pocketnav.venue.build", "venue_from", "venue of walks (calibration, floors, corridors)"),
    ("pocketnav.venue.build", "fingerprints", "fingerprint maps"),
    ("pocketnav.venue.build", "choose_heading_tau", "leave-route-out: heading stage, the rest"),
    ("pocketnav.venue.build", "choose_settings", "leave-route-out: settings stage, the rest"),
    ("pocketnav.venue.build", "knn_fixes", "leave-route-out: kNN fixes"),
    ("pocketnav.venue.build", "prior_track", "leave-route-out: prior tracks"),
    ("pocketnav.venue.build", "_events", "leave-route-out: step events"),
    ("pocketnav.venue.build", "baro_floors", "leave-route-out: floors"),
    ("pocketnav.venue.build", "filter_events", "leave-route-out: EKF runs"),
    ("pocketnav.venue.build", "score_walk", "leave-route-out: scoring"),
    ("pocketnav.venue.crossval", "heading_errors", "leave-route-out: heading stage, the rest"),
    ("pocketnav.venue.crossval", "settings_errors", "leave-route-out: settings stage, the rest"),
    ("pocketnav.venue.crossval", "knn_fixes_ks", "leave-route-out: kNN fixes"),
    ("pocketnav.venue.crossval", "prior_track", "leave-route-out: prior tracks"),
    ("pocketnav.venue.crossval", "_events", "leave-route-out: step events"),
    ("pocketnav.venue.crossval", "baro_floors", "leave-route-out: floors"),
    ("pocketnav.venue.crossval", "run_states", "leave-route-out: EKF runs"),
    ("pocketnav.venue.crossval", "filter_events", "leave-route-out: EKF runs"),
    ("pocketnav.venue.crossval", "score_walk", "leave-route-out: scoring"),
    ("pocketnav.venue.crossval:WalkScorer", "event_set", "leave-route-out: scoring"),
    ("pocketnav.venue.crossval:WalkScorer", "errors", "leave-route-out: scoring"),
    ("pocketnav.venue.crossval:WalkScorer", "of_run", "leave-route-out: scoring"),
    ("pocketnav.venue.crossval:WalkScorer", "of_steps", "leave-route-out: scoring"),
    ("pocketnav.venue.build", "transmitter_table", "transmitter fits"),
    ("pocketnav.venue.commands", "attach_walkable", "walkable space and its leave-route-out"),
    ("pocketnav.venue.model:Venue", "save", "write the venue"),
]


def _wrap(f: Callable[..., Any], label: str) -> Callable[..., Any]:
    def timed(*a: Any, **k: Any) -> Any:
        t0 = time.thread_time()
        _STACK.append(0.0)
        try:
            return f(*a, **k)
        finally:
            dt = time.thread_time() - t0
            EXCLUSIVE[label] += dt - _STACK.pop()
            CALLS[label] += 1
            if _STACK:
                _STACK[-1] += dt
    return timed


def instrument() -> None:
    for where, name, label in STAGES:
        mod_name, _, cls = where.partition(":")
        try:
            owner: Any = importlib.import_module(mod_name)
        except ImportError:  # a checkout from before that module
            continue
        if cls:
            owner = getattr(owner, cls)
        if hasattr(owner, name):
            setattr(owner, name, _wrap(getattr(owner, name), label))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023/logfiles"))
    ap.add_argument("--out", type=Path, default=None, help="keep the venue file here")
    a = ap.parse_args()
    instrument()
    from pocketnav.venue.commands import venue_build

    with tempfile.TemporaryDirectory() as d:
        out = a.out or Path(d) / "venue.json"
        t0, c0, w0 = time.thread_time(), time.process_time(), time.perf_counter()
        venue_build([a.data], out)
        total = time.thread_time() - t0
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        digest = hashlib.sha256(out.read_bytes()).hexdigest()
    print(f"venue build of {a.data}: thread {total:.2f} s, process {cpu:.2f} s, wall {wall:.2f} s"
          f"; venue file sha256 {digest}")
    print("| stage | calls | thread s |\n|---|---|---|")
    for label, s in sorted(EXCLUSIVE.items(), key=lambda kv: -kv[1]):
        print(f"| {label} | {CALLS[label]} | {s:.2f} |")
    print(f"| the rest | | {total - sum(EXCLUSIVE.values()):.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
