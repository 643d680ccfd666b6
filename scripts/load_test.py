"""Load test of the positioning service on 127.0.0.1 (issue 14).

``N`` concurrent sessions each replay an IPIN 2023 logfile into one ``pocketnav serve`` child
process at ``speed`` times real time in ``batch_s`` batches, for ``duration_s`` seconds of wall
time (a session whose logfile ends sooner stops there). The run is bounded in count (``duration_s
* speed / batch_s`` batches per session at most) and in time: no batch is posted after
``max_wall_s`` of wall time (per wave), so a server that cannot keep up ends the run with fewer
batches posted (reported) instead of running on. Measured: every batch's round trip
(posted batch -> its estimate in the answer), the errors, the lost batches (posted by the client
but not counted by the server), and the server's resident memory before the sessions and at its
peak (sampled every 0.5 s), per session, and the CPU seconds of the server process (and of this
load generator) over the posting waves: per batch the server counted, and the cores the offered
rate (sessions x speed / batch_s batches per second) needs at that cost (``cpu``). The sessions
are closed after the waves (each close runs the batch pipeline once; its CPU is ``close_s``).
With ``--kill-restart`` the server is killed (SIGKILL)
half-way, restarted on the same ``--state-dir`` and every session continues from its checkpoint;
each final track is then compared with an uninterrupted in-process run of the same batches.

    PYTHONPATH=src python scripts/load_test.py --sessions 50 --speed 10 --duration 60
    PYTHONPATH=src python scripts/load_test.py --sessions 4 --duration 20 --kill-restart

Prints one JSON document (and writes it with ``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "ipin2023"
SURVEY = ["IPIN2023_T3_TrainingTrial23_repetition01.txt",
          "IPIN2023_T3_TrainingTrial27_repetition01.txt"]


def build_venue(folder: Path) -> Path:
    """A venue from two survey logfiles of the shared data (what the tests use too)."""
    from pocketnav.venue.commands import venue_build

    (folder / "survey").mkdir(parents=True, exist_ok=True)
    for name in SURVEY:
        shutil.copy(ROOT / "logfiles" / name, folder / "survey" / name)
    for name in ("references.csv", "BLE_Locations.csv"):
        shutil.copy(ROOT / name, folder / name)
    venue_build([folder / "survey"], folder / "venue.json")
    return folder / "venue.json"


def _rss_mb(pid: int) -> float:
    for ln in Path(f"/proc/{pid}/status").read_text().splitlines():
        if ln.startswith("VmRSS:"):
            return float(ln.split()[1]) / 1024.0
    return float("nan")


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far (its threads included)."""
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def run(n_sessions: int = 50, speed: float = 10.0, duration_s: float = 60.0,
        batch_s: float = 1.0, venue: Path | None = None, kill_restart: bool = False,
        workdir: Path | None = None, max_wall_s: float = 300.0) -> dict[str, Any]:
    import httpx

    from pocketnav.errors import InputError
    from pocketnav.service.replay import (
        ReplayResult,
        free_port,
        logfile_batches,
        replay,
        start_server,
    )

    tmp = Path(tempfile.mkdtemp(prefix="pocketnav-load-")) if workdir is None else workdir
    venue = build_venue(tmp / "site") if venue is None else venue
    logs = sorted(p for p in (ROOT / "logfiles").glob("*.txt") if p.name not in SURVEY)
    state = tmp / "state"
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    n_batches = max(1, int(duration_s * speed / batch_s))
    stop_first = n_batches // 2 if kill_restart else n_batches
    server = {"proc": start_server(venue, port, state)}
    base_mb = _rss_mb(server["proc"].pid)
    peak = {"mb": base_mb}
    done = threading.Event()

    def monitor() -> None:
        while not done.is_set():
            try:
                peak["mb"] = max(peak["mb"], _rss_mb(server["proc"].pid))
            except OSError:
                pass
            time.sleep(0.5)

    threading.Thread(target=monitor, daemon=True).start()
    results: list[Any] = [None] * n_sessions
    sessions: list[tuple[str, str]] = []
    with httpx.Client(base_url=url, timeout=120) as c:
        for _ in range(n_sessions):
            d = c.post("/sessions").json()
            sessions.append((d["id"], d["token"]))

    def client(i: int, stop: int, close: bool, deadline: float) -> None:
        try:
            with httpx.Client(base_url=url, timeout=120) as c:
                res = replay(logs[i % len(logs)], url, speed, batch_s, client=c,
                             session=sessions[i], stop_after=stop, close=close,
                             deadline=deadline)
        except InputError as exc:  # the connection failed: an error of this session, the run
            res = ReplayResult(sessions[i][0])  # goes on (its batches posted so far are
            res.errors.append(f"session {i}: {exc}")  # not known to this client: lost)
        prev = results[i]
        if prev is not None:
            res.latency_s = prev.latency_s + res.latency_s
            res.errors = prev.errors + res.errors
            res.posted += prev.posted
        results[i] = res

    cpu = {"server_s": 0.0, "load_generator_s": 0.0}

    def wave(stop: int, close: bool) -> float:
        t0 = time.perf_counter()
        c0, g0 = _cpu_s(server["proc"].pid), time.process_time()
        threads = [threading.Thread(target=client, args=(i, stop, close, t0 + max_wall_s))
                   for i in range(n_sessions)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        cpu["server_s"] += _cpu_s(server["proc"].pid) - c0
        cpu["load_generator_s"] += time.process_time() - g0
        return time.perf_counter() - t0

    wall = wave(stop_first, close=False)
    restart_s = None
    if kill_restart:
        server["proc"].kill()
        server["proc"].wait()
        t0 = time.perf_counter()
        server["proc"] = start_server(venue, port, state)
        restart_s = time.perf_counter() - t0
        wall += wave(n_batches - stop_first, close=False)
    c0 = _cpu_s(server["proc"].pid)  # the closes (each runs the batch pipeline once), apart
    with httpx.Client(base_url=url, timeout=300) as c:
        for i, (sid, token) in enumerate(sessions):
            r = c.delete(f"/sessions/{sid}", headers={"Authorization": f"Bearer {token}"})
            if r.status_code != 200:
                results[i].errors.append(f"close: {r.status_code} {r.text[:200]}")
            else:
                results[i].final = r.json()
    cpu["close_s"] = _cpu_s(server["proc"].pid) - c0
    done.set()
    lat = np.array([x for r in results for x in r.latency_s])
    posted = sum(r.posted for r in results)
    counted = sum(int(r.final.get("batches", 0)) for r in results)
    errors = [e for r in results for e in r.errors]
    from pocketnav import __version__
    from pocketnav.csvio import file_sha256

    out: dict[str, Any] = {
        "pocketnav": __version__, "host": "127.0.0.1",
        "inputs": {"venue_sha256": file_sha256(venue),
                   "logfiles": [logs[i % len(logs)].name for i in range(n_sessions)]},
        "sessions": n_sessions, "speed": speed, "duration_s": duration_s, "batch_s": batch_s,
        "max_wall_s": max_wall_s, "batches_scheduled": n_batches * n_sessions, "wall_s": wall,
        "batches_posted": posted, "batches_counted_by_server": counted,
        "lost_batches": posted - counted, "errors": len(errors), "first_errors": errors[:3],
        "latency_ms": {"p50": float(np.percentile(lat, 50) * 1e3),
                       "p99": float(np.percentile(lat, 99) * 1e3),
                       "max": float(lat.max() * 1e3)},
        "server_rss_mb": {"before": base_mb, "peak": peak["mb"]},
        "cpu": _cpu_bound(cpu, counted, posted, wall, n_sessions * speed / batch_s),
        "mb_per_session": (peak["mb"] - base_mb) / n_sessions,
        "targets": {"p99_ms": 50.0, "errors": 0, "lost_batches": 0}}
    out["met"] = (out["errors"] == 0 and out["lost_batches"] == 0
                  and out["latency_ms"]["p99"] <= 50.0)
    if kill_restart:
        from pocketnav.live import Tracker

        same = 0
        with httpx.Client(base_url=url, timeout=120) as c:
            for i, (sid, token) in enumerate(sessions):
                got = c.get(f"/sessions/{sid}/track",
                            headers={"Authorization": f"Bearer {token}"}).json()
                ref = Tracker.from_file(venue, "fused")
                n_i = int(results[i].final.get("batches", 0))  # what the server counted
                for _, text in logfile_batches(logs[i % len(logs)], batch_s)[:n_i]:
                    ref.feed_lines(text)
                ref.finish()
                same += int(np.array_equal(got["x_m"], ref.track().x_m)
                            and np.array_equal(got["t_s"], ref.track().t_s))
        out["kill_restart"] = {"restart_s": restart_s, "sessions_equal_to_uninterrupted": same}
        out["met"] = out["met"] and same == n_sessions
    server["proc"].kill()
    server["proc"].wait()
    if workdir is None:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def _cpu_bound(cpu: dict[str, float], counted: int, posted: int, wall: float,
               offered_per_s: float) -> dict[str, Any]:
    """The CPU the server spent per batch it handled (while the batches were posted; the
    closes after them are ``close_s``), and what the offered rate needs of the machine's cores
    at that cost (the load generator runs on the same cores)."""
    per = cpu["server_s"] / max(counted, 1)
    cores = os.cpu_count() or 1
    return {"server_s": cpu["server_s"], "load_generator_s": cpu["load_generator_s"],
            "close_s": cpu["close_s"],
            "server_ms_per_batch": per * 1e3,
            "load_generator_ms_per_batch": cpu["load_generator_s"] / max(posted, 1) * 1e3,
            "batches_per_s_offered": offered_per_s, "batches_per_s_served": counted / wall,
            "cores": cores, "server_cores_needed": offered_per_s * per,
            "cores_needed_with_generator": offered_per_s * (
                per + cpu["load_generator_s"] / max(posted, 1)),
            "server_utilisation": cpu["server_s"] / wall}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sessions", type=int, default=50)
    ap.add_argument("--speed", type=float, default=10.0)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--batch-s", type=float, default=1.0)
    ap.add_argument("--venue", type=Path)
    ap.add_argument("--kill-restart", action="store_true")
    ap.add_argument("--max-wall", type=float, default=300.0,
                    help="post no batch after this many seconds of wall time (per wave)")
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    if not (ROOT / "logfiles").is_dir():
        print(f"no shared data at {ROOT}", file=sys.stderr)
        return 2
    res = run(a.sessions, a.speed, a.duration, a.batch_s, a.venue, a.kill_restart,
              max_wall_s=a.max_wall)
    text = json.dumps(res, indent=2)
    print(text)
    if a.out:
        a.out.write_text(text + "\n")
    return 0 if res["met"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
