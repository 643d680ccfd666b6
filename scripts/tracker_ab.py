"""The live tracker's CPU per stream at another commit and at this checkout, in ONE process, run
alternately (issue 14; ``docs/service.md``, the tracker's bench rows).

Timing one tree after the other in separate processes on a shared machine measures the machine
as much as the code (the same tree's CPU moved by a third from run to run). This script imports
the other commit's package under another name (``pocketnav_base``: its files from ``git archive``,
their ``pocketnav`` imports renamed) next to this checkout's ``pocketnav``, and times both on the
same stream round after round, the order swapped every round: the 5-minute IPIN 2023 logfile
``Trial51_repetition02`` in 1 s batches into ``Tracker(venue, "fused")`` (``feed_lines`` and
``estimate`` per batch, then ``finish``: the bench's loop), the feed alone (``update=False``), and
the batch track of the file (read + prepare + track), each with ``time.thread_time``. Each row
and the medians are printed as JSON; every round checks that the finished track equals the batch
track. The venue is the bench's (``scripts/load_test.py``'s ``build_venue``).

    PYTHONPATH=src OMP_NUM_THREADS=1 python scripts/tracker_ab.py --base ec50562 --rounds 7
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import io
import json
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / ".." / "shared" / "data" / "ipin2023"
FIVE_MIN = "IPIN2023_T3_TrainingTrial51_repetition02.txt"
_DOTTED = re.compile(r"\bpocketnav\.(?=[a-z_])")  # pocketnav.x in imports and module names
_BARE = re.compile(r"^import pocketnav$", re.M)


def base_package(commit: str, into: Path) -> Path:
    """``src/pocketnav`` of ``commit`` as the package ``pocketnav_base`` under ``into``."""
    blob = subprocess.run(["git", "-C", str(HERE.parent), "archive", commit, "src/pocketnav"],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(into, filter="data")
    pkg = into / "pocketnav_base"
    (into / "src" / "pocketnav").rename(pkg)
    for p in pkg.rglob("*.py"):
        text = _DOTTED.sub("pocketnav_base.", p.read_text(encoding="utf-8"))
        text = text.replace("from pocketnav import ", "from pocketnav_base import ")
        p.write_text(_BARE.sub("import pocketnav_base as pocketnav", text), encoding="utf-8")
    return into


def runners(pkg: str, venue_file: Path, path: Path) -> tuple[Callable[[], Any], ...]:
    """(batch, stream, feed) of one package on the logfile."""
    def m(name: str) -> Any:
        return importlib.import_module(f"{pkg}.{name}")

    venue = m("venue.model").Venue.load(venue_file)
    _, locs, _ = m("venue.io").site([path])
    batches = m("service.replay").logfile_batches(path, 1.0)
    tracker = m("live").Tracker
    read, prep, track = m("venue.io").read_recording, m("venue.walk").prepare, \
        m("venue.track").track_walk

    def batch() -> Any:
        return track(prep(read(path, venue.frame, locs)), venue, "fused")

    def stream() -> tuple[Any, float]:
        tr = tracker(venue, "fused", ble_locations=locs)
        for _, text in batches:
            tr.feed_lines(text)
            tr.estimate()
        c = time.thread_time()
        tr.finish()
        return tr, time.thread_time() - c

    def feed() -> None:
        tr = tracker(venue, "fused", ble_locations=locs)
        for _, text in batches:
            tr.feed_lines(text, update=False)

    return batch, stream, feed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="ec50562", help="the commit to compare with")
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args(argv)
    path = DATA / "logfiles" / FIVE_MIN
    if not path.is_file():
        print(f"no shared data at {DATA}", file=sys.stderr)
        return 2
    spec = importlib.util.spec_from_file_location("load_test", HERE / "load_test.py")
    assert spec is not None and spec.loader is not None
    load_test = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(load_test)
    with tempfile.TemporaryDirectory() as d:
        sys.path.insert(0, str(base_package(args.base, Path(d) / "base")))
        venue_file = load_test.build_venue(Path(d) / "venue")
        impl = {"base": runners("pocketnav_base", venue_file, path),
                "this": runners("pocketnav", venue_file, path)}
        want = impl["this"][0]()
        for batch, stream, feed in impl.values():  # warm-up: compiled kernels, caches
            batch()
            stream()
            feed()
        rows: dict[str, list[dict[str, Any]]] = {k: [] for k in impl}
        for r in range(args.rounds):
            for k in (("base", "this") if r % 2 == 0 else ("this", "base")):
                batch, stream, feed = impl[k]
                c = time.thread_time()
                batch()
                b = time.thread_time() - c
                c = time.thread_time()
                tr, fin = stream()
                t = time.thread_time() - c
                c = time.thread_time()
                feed()
                f = time.thread_time() - c
                row = {"round": r, "tree": k, "batch_cpu_s": b, "tracker_cpu_s": t,
                       "feed_cpu_s": f, "slowdown_cpu_x": t / b, "feed_only_cpu_x": f / b,
                       "updates_cpu_x": (t - f - fin) / b, "finish_cpu_x": fin / b,
                       "equal_to_batch": bool(np.array_equal(tr.track().xy_m, want.xy_m))}
                rows[k].append(row)
                print(json.dumps(row), flush=True)
    keys = ("batch_cpu_s", "tracker_cpu_s", "feed_cpu_s", "slowdown_cpu_x", "feed_only_cpu_x",
            "updates_cpu_x", "finish_cpu_x")
    med = {k: {q: statistics.median(x[q] for x in v) for q in keys} for k, v in rows.items()}
    paired = [a["tracker_cpu_s"] / b["tracker_cpu_s"] for a, b in zip(rows["this"], rows["base"],
                                                                       strict=True)]
    print(json.dumps({"base": args.base, "rounds": args.rounds, "median": med,
                      "tracker_cpu_this_over_base_per_round": paired,
                      "all_equal_to_batch": all(x["equal_to_batch"] for v in rows.values()
                                                for x in v)}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
