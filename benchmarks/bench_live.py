"""Live positioning (issue 14): the tracker's per-sample cost against the batch pipeline, and the
service's load test.

``live.tracker_per_sample``: a 5-minute IPIN 2023 logfile streamed into :class:`Tracker` in 1 s
batches (the service's pattern: the estimate after every batch; the venue path is incremental,
:mod:`pocketnav.live.venue_live`) against the batch track of the same file (read + prepare +
track), both per sensor line; the finish (one batch re-run) counts. Target: <= 2x batch per
sample. Also reported: what feeding the lines alone costs (checked, reordered, no pipeline run)
and the finish, each over the batch, which is where the ratio goes; and the same ratios in CPU
time of the process (``*_cpu_*``: one thread, so steadier than wall time when other jobs share
the cores); and the CPU per batch of what the service does with a posted batch apart from
HTTP (``service_cpu_ms_per_batch``: the tracker, the checkpoint, the state's JSON).

``python benchmarks/bench_live.py`` (not a benchmark of ``run.py``): where a batch's CPU goes
on the same stream (:func:`step_parts`).

``live.load_50_sessions``: ``scripts/load_test.py`` (50 sessions replaying logfiles at 10x for
``LOAD_DURATION_S`` s on 127.0.0.1): no error, no lost batch, p99 posted batch -> estimate
<= 50 ms; memory per session reported. Skipped without the shared data.
"""

from __future__ import annotations

import importlib.util
import os
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent / ".." / "shared" / "data" / "ipin2023"
FIVE_MIN = "IPIN2023_T3_TrainingTrial51_repetition02.txt"
LOAD_DURATION_S = float(os.environ.get("POCKETNAV_LOAD_DURATION_S", "60"))


def _skip(name: str) -> dict:
    return {"name": name, "skipped": f"no shared data at {ROOT}", "ours_s": None,
            "baseline": "-", "baseline_s": None, "target": "-", "met": None}


def _load_script():
    spec = importlib.util.spec_from_file_location("load_test", HERE.parent / "scripts"
                                                  / "load_test.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _service_batch_cpu(venue_file: Path, batches: list, state: Path) -> dict:
    """CPU per batch of what the service does with a posted batch, apart from HTTP: the
    session's tracker (feed + incremental step), its checkpoint (log line + state file) and its
    state as JSON, over the batches after the first 60 (the session is tracking by then)."""
    import json

    from pocketnav.service.sessions import SessionStore

    store = SessionStore(venue_file, state)
    s, _ = store.create(None, {}, None, None)
    cpu = {"tracker": 0.0, "checkpoint": 0.0, "state_json": 0.0}
    for k, (_, text) in enumerate(batches):
        c0 = time.process_time()
        s.tracker.feed_lines(text, refuse_late=True)
        s.batches += 1
        c1 = time.process_time()
        store.save(s, text)
        c2 = time.process_time()
        json.dumps(s.state())
        if k >= 60:
            cpu["tracker"] += c1 - c0
            cpu["checkpoint"] += c2 - c1
            cpu["state_json"] += time.process_time() - c2
    n = max(len(batches) - 60, 1)
    return {k: v / n * 1e3 for k, v in cpu.items()}


def bench_tracker_per_sample() -> dict:
    name = "live.tracker_per_sample"
    path = ROOT / "logfiles" / FIVE_MIN
    if not path.is_file():
        return _skip(name)
    from pocketnav.live import Tracker
    from pocketnav.service.replay import logfile_batches
    from pocketnav.venue.io import read_recording, site
    from pocketnav.venue.model import Venue
    from pocketnav.venue.track import track_walk
    from pocketnav.venue.walk import prepare

    with tempfile.TemporaryDirectory() as d:
        venue_file = _load_script().build_venue(Path(d))
        venue = Venue.load(venue_file)
        _, locs, _ = site([path])
        batches = logfile_batches(path, 1.0)
        n = sum(t.count("\n") + 1 for _, t in batches)

        def batch() -> object:
            return track_walk(prepare(read_recording(path, venue.frame, locs)), venue, "fused")

        batch()  # compile
        t0, c0 = time.perf_counter(), time.process_time()
        want = batch()
        base, base_cpu = time.perf_counter() - t0, time.process_time() - c0
        tr = Tracker(venue, "fused", ble_locations=locs)
        per_batch, per_batch_cpu = [], []
        t0, c0 = time.perf_counter(), time.process_time()
        for _, text in batches:
            t1, c1 = time.perf_counter(), time.process_time()
            tr.feed_lines(text)
            tr.estimate()
            per_batch.append(time.perf_counter() - t1)
            per_batch_cpu.append(time.process_time() - c1)
        t2 = time.perf_counter()
        tr.finish()
        ours, ours_cpu = time.perf_counter() - t0, time.process_time() - c0
        finish = time.perf_counter() - t2
        same = bool(np.array_equal(tr.track().xy_m, want.xy_m))  # type: ignore[attr-defined]
        service = _service_batch_cpu(venue_file, batches, Path(d) / "state")
        feed = Tracker(venue, "fused", ble_locations=locs)
        t0, c0 = time.perf_counter(), time.process_time()
        for _, text in batches:
            feed.feed_lines(text, update=False)
        feed_only, feed_cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"name": name, "ours_s": ours / n, "baseline": "the batch track of the same file "
            "(read + prepare + track), per line", "baseline_s": base / n,
            "target": "<= 2x batch per sample", "met": ours <= 2.0 * base,
            "slowdown_x": ours / base, "lines": n, "batches": len(batches),
            "batch_update_ms": {"median": float(np.median(per_batch) * 1e3),
                                "last": float(per_batch[-1] * 1e3)},
            "equal_to_batch": same, "incremental": tr._inc is not None,
            "finish_x": finish / base, "feed_only_x": feed_only / base,
            "updates_x": (ours - finish - feed_only) / base,
            # CPU time of this process (one thread): steadier than wall time on a shared machine
            "slowdown_cpu_x": ours_cpu / base_cpu, "feed_only_cpu_x": feed_cpu / base_cpu,
            "batch_update_cpu_ms": {"median": float(np.median(per_batch_cpu) * 1e3)},
            "batch_cpu_s": base_cpu, "tracker_cpu_s": ours_cpu,
            "service_cpu_ms_per_batch": service}


def bench_load_50_sessions() -> dict:
    name = "live.load_50_sessions"
    if not (ROOT / "logfiles").is_dir():
        return _skip(name)
    res = _load_script().run(50, 10.0, LOAD_DURATION_S)
    return {"name": name, "ours_s": res["latency_ms"]["p99"] / 1e3,
            "baseline": "the 50 ms target", "baseline_s": 0.05,
            "target": "p99 <= 50 ms, no error, no lost batch", "met": res["met"]} | res


def step_parts() -> dict:
    """Where a batch's CPU goes on the bench's stream: CPU per batch (ms) of the tracker's and
    the incremental step's parts (nested: ``step`` holds ``session`` (the window's session,
    :class:`pocketnav.live.window.WindowReader`, which holds ``session_from_rows`` when a
    window is read by the reader), ``_steps``, ``_fixes``, ...), after 80 batches of warm-up
    (the kernels compiled); ``windows_lean`` / ``windows_reader`` count how each window's
    session was made. Each part is timed by
    a wrapper for the run, which adds its own few microseconds a call."""
    import collections

    import pocketnav.live.tracker as trm
    import pocketnav.live.venue_live as vl
    import pocketnav.live.window as lw
    import pocketnav.readers.getsensordata as gsd
    from pocketnav.live import Tracker
    from pocketnav.service.replay import logfile_batches
    from pocketnav.venue.io import site
    from pocketnav.venue.model import Venue

    path = ROOT / "logfiles" / FIVE_MIN
    acc: dict[str, float] = collections.defaultdict(float)
    saved: list[tuple[object, str, object]] = []

    def wrap(ns: object, name: str) -> None:
        f = getattr(ns, name)

        def timed(*a: object, **k: object) -> object:
            c = time.process_time()
            try:
                return f(*a, **k)
            finally:
                acc[name] += time.process_time() - c
        saved.append((ns, name, f))
        setattr(ns, name, timed)

    with tempfile.TemporaryDirectory() as d:
        venue = Venue.load(_load_script().build_venue(Path(d)))
        _, locs, _ = site([path])
        batches = logfile_batches(path, 1.0)
        for n in ("epoch_rss", "knn_by_floor", "grid_steps", "run_venue_ekf"):
            wrap(vl, n)
        for n in ("session_from_rows", "_read_posi", "_read_pressure", "_read_orientation"):
            wrap(lw, n)  # the window's session: the reader when a window needs it, and the
        for n in ("session", "_wifi", "_ble"):  # reader's functions it calls
            wrap(lw.WindowReader, n)
        for n in ("_read_imu", "_read_wifi", "_read_ble"):
            wrap(gsd, n)
        for n in ("step", "_steps", "_fixes", "_filter", "_events", "_running_offset",
                  "_advance_rows"):
            wrap(vl.VenueIncremental, n)
        for n in ("_make_estimate", "_release"):
            wrap(trm.Tracker, n)
        wrap(trm, "check_lines")
        try:
            warm = Tracker(venue, "fused", ble_locations=locs)
            for _, text in batches[:80]:
                warm.feed_lines(text)
            acc.clear()
            tr = Tracker(venue, "fused", ble_locations=locs)
            c0 = time.process_time()
            for _, text in batches:
                tr.feed_lines(text)
                tr.estimate()
            loop = time.process_time() - c0
        finally:
            for ns, name, f in reversed(saved):
                setattr(ns, name, f)
    n_b = len(batches)
    assert tr._inc is not None
    return {"batches": n_b, "loop_cpu_ms_per_batch": loop / n_b * 1e3,
            "windows_lean": tr._inc.reader.n_lean, "windows_reader": tr._inc.reader.n_reader,
            "parts_cpu_ms_per_batch": {k: round(v / n_b * 1e3, 3) for k, v in
                                       sorted(acc.items(), key=lambda kv: -kv[1])}}


BENCHMARKS = [bench_tracker_per_sample, bench_load_50_sessions]


if __name__ == "__main__":  # python benchmarks/bench_live.py: the parts of a batch's CPU
    import json

    print(json.dumps(step_parts() if ROOT.is_dir() else _skip("step_parts"), indent=1))
