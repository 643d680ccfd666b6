"""Real venue (issue 12): tracking a 5-minute logfile, venue build on the 38 shared IPIN 2023
logfiles, and ipin-eval on them, each against reading the same files in the same run.

Targets: tracking <= 2 s after compilation, venue build <= 60 s, ipin-eval <= 180 s (2 cores). The
shared data must be at ../shared/data/ipin2023 (the benchmarks are skipped without it).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from run import best_of

ROOT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "ipin2023"
FIVE_MIN = "IPIN2023_T3_TrainingTrial51_repetition02.txt"  # 302 s, three floors


def _skip(name: str) -> dict:
    return {"name": name, "skipped": f"no shared data at {ROOT}", "ours_s": None,
            "baseline": "-", "baseline_s": None, "target": "-", "met": None}


def _read_all() -> list:
    from pocketnav.venue.io import expand, read_recordings
    from pocketnav.venue.io import site as site_files

    recs = expand([ROOT / "logfiles"])
    frame, locs, _ = site_files(recs)
    return read_recordings(recs, frame, locs)[0]


def bench_track_five_minutes() -> dict:
    if not (ROOT / "logfiles" / FIVE_MIN).is_file():
        return _skip("venue.track_5min_logfile")
    from pocketnav.venue import build_venue, prepare, track_walk
    from pocketnav.venue.io import read_recording
    from pocketnav.venue.io import site as site_files

    path = ROOT / "logfiles" / FIVE_MIN
    frame, locs, _ = site_files([path])
    walks = [prepare(s) for _, s in _read_all()[:8]]
    venue = build_venue(walks, frame)
    track_walk(prepare(read_recording(path, frame, locs)), venue, "fused")  # compile
    ours = best_of(lambda: track_walk(prepare(read_recording(path, frame, locs)), venue, "fused"),
                   repeat=3)
    base = best_of(lambda: read_recording(path, frame, locs), repeat=3)
    return {"name": "venue.track_5min_logfile", "ours_s": ours,
            "baseline": "reading the logfile alone", "baseline_s": base,
            "target": "<= 2 s (read + prepare + track)", "met": ours <= 2.0}


def bench_venue_build_38() -> dict:
    if not (ROOT / "logfiles").is_dir():
        return _skip("venue.build_38_logfiles")
    from pocketnav.venue.commands import venue_build

    c0 = time.process_time()
    base = best_of(_read_all, repeat=1)
    base_cpu = time.process_time() - c0
    with tempfile.TemporaryDirectory() as d:
        t0, c0 = time.perf_counter(), time.process_time()
        venue_build([ROOT / "logfiles"], Path(d) / "venue.json")
        ours, ours_cpu = time.perf_counter() - t0, time.process_time() - c0
    # the CPU seconds as well: on a shared machine the wall time is mostly the others' load
    return {"name": "venue.build_38_logfiles", "ours_s": ours, "ours_cpu_s": ours_cpu,
            "baseline": "reading the 38 logfiles alone", "baseline_s": base,
            "baseline_cpu_s": base_cpu, "target": "<= 60 s", "met": ours <= 60.0}


def bench_ipin_eval_38() -> dict:
    if not (ROOT / "logfiles").is_dir():
        return _skip("venue.ipin_eval_38_logfiles")
    from pocketnav.ipin_eval import ipin_eval
    from pocketnav.venue.commands import venue_build

    base = best_of(_read_all, repeat=1)
    with tempfile.TemporaryDirectory() as d:
        venue_build([ROOT / "logfiles"], Path(d) / "venue.json")
        t0 = time.perf_counter()
        ipin_eval(Path(d) / "venue.json", ROOT, Path(d) / "ev")
        ours = time.perf_counter() - t0
    return {"name": "venue.ipin_eval_38_logfiles", "ours_s": ours,
            "baseline": "reading the 38 logfiles alone", "baseline_s": base,
            "target": "<= 180 s", "met": ours <= 180.0}


BENCHMARKS = [bench_track_five_minutes, bench_venue_build_38, bench_ipin_eval_38]
