"""Simulator: the whole paper replica (three paths + calibration walk, files written) on one core.

Baseline: writing the same four session folders alone (``write_session`` of sessions simulated
beforehand), i.e. the share of the time that is file I/O rather than simulation. Target: the whole
replica in <= 10 s.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from pocketnav.session import write_session
from pocketnav.sim import REPLICA, load_scenario, simulate, simulate_session

from run import best_of


def bench_simulate_replica() -> dict:
    sc = load_scenario(REPLICA)
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "rep"

        def run() -> None:
            shutil.rmtree(out, ignore_errors=True)
            simulate(sc, out)

        ours = best_of(run, repeat=3)
        sessions = {n: simulate_session(sc, n) for n in sc.path_names}
        in_memory = best_of(lambda: [simulate_session(sc, n) for n in sc.path_names], repeat=3)

        def write_only() -> None:
            shutil.rmtree(out, ignore_errors=True)
            for n, s in sessions.items():
                write_session(s, out / n)

        base = best_of(write_only, repeat=3)
    n_imu = sum(len(s.imu) for s in sessions.values())
    return {"name": "sim.replica_3_paths_plus_calibration", "ours_s": ours,
            "baseline": "writing the 4 session folders alone (no simulation)", "baseline_s": base,
            "target": "<= 10 s", "met": ours <= 10.0, "simulate_in_memory_s": in_memory,
            "imu_samples": n_imu}


BENCHMARKS = [bench_simulate_replica]
