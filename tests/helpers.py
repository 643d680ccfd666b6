"""Small builders shared by tests (not fixtures: plain functions)."""

from __future__ import annotations

import numpy as np

from pocketnav.records import Anchors, ImuLog, Landmarks, WifiScans
from pocketnav.session import Session, new_meta


def small_session(seed: int = 0, duration_s: float = 20.0, rate_hz: float = 100.0) -> Session:
    """A small, valid session: jittery 100 Hz IMU, phone and watch scans, 5 anchors, 3 landmarks."""
    rng = np.random.default_rng(seed)
    n = int(duration_s * rate_hz)
    t = np.cumsum(rng.normal(1 / rate_hz, 0.0005, n))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + rng.normal(0, 0.2, (n, 3))
    gyr = rng.normal(0, 0.3, (n, 3))
    ids = np.array([f"ap{i}" for i in range(5)])
    anchors = Anchors(ids, rng.uniform(0, 50, 5), rng.uniform(0, 30, 5))
    wifi = {}
    for dev, off in (("phone", 0.1), ("watch", 0.55)):
        ts, sid, aid, rss = [], [], [], []
        for k in range(int(duration_s)):
            heard = ids[rng.random(5) < 0.6]
            for a in heard:
                ts.append(k + off)
                sid.append(k)
                aid.append(a)
                rss.append(float(rng.integers(-90, -40)))
        wifi[dev] = WifiScans(ts, sid, aid, rss, dev)
    lm = Landmarks([t[0] + 1, t[0] + 10, t[0] + 19], [0.0, 10.0, 10.0], [0.0, 0.0, 8.0])
    meta = new_meta(name="small", devices={"phone": {"imu_rate_hz_claimed": rate_hz, "wifi": True},
                                           "watch": {"wifi": True}},
                    start_pose={"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0})
    return Session(meta=meta, imu=ImuLog(t, acc, gyr), wifi=wifi, anchors=anchors, landmarks=lm)


def walk_with_stretch(rate_radps: float, t0: float, t1: float, gyro: bool = True
                       ) -> tuple[ImuLog, np.ndarray]:
    """120 s of walking at 1.8 steps/s turning at 0.3 rad/s (hand-held), ``rate_radps`` from
    ``t0`` to ``t1``; and its step times."""
    t = np.arange(0.0, 120.0, 0.02)
    acc = np.column_stack([np.zeros(len(t)), np.zeros(len(t)),
                           9.81 + 2.0 * np.sin(2 * np.pi * 1.8 * t)])
    rate = np.where((t >= t0) & (t < t1), rate_radps, 0.3)
    w = rate[:, None] * np.column_stack([np.sin(2 * np.pi * 0.9 * t),
                                         np.cos(2 * np.pi * 0.9 * t), np.zeros(len(t))])
    return ImuLog(t, acc, w if gyro else None), np.arange(0.1, 120.0, 1 / 1.8)
