"""Session folder I/O: reading one hour of 100 Hz IMU against numpy.loadtxt on the same file."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from pocketnav.records import ImuLog
from pocketnav.session import Session, new_meta, read_session, write_session

from run import best_of


def bench_read_hour_imu() -> dict:
    rng = np.random.default_rng(0)
    n = 360_000
    t = np.cumsum(rng.normal(0.01, 0.0005, n))
    acc = rng.normal([0, 0, 9.81], 1.0, (n, 3)).round(4)
    gyr = rng.normal(0, 0.5, (n, 3)).round(5)
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d) / "s"
        write_session(Session(meta=new_meta(), imu=ImuLog(t, acc, gyr)), folder)
        ours = best_of(lambda: read_session(folder), repeat=2)
        base = best_of(lambda: np.loadtxt(folder / "imu_phone.csv", delimiter=",", skiprows=1),
                       repeat=2)
    return {"name": "session.read_1h_imu_100hz", "ours_s": ours, "baseline": "numpy.loadtxt (no checks)",
            "baseline_s": base, "target": ">= 0.5x", "met": base / ours >= 0.5}


BENCHMARKS = [bench_read_hour_imu]
