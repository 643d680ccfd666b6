"""The service's warm-up: before it accepts sessions, one tracker of the service's default method
runs on a few seconds of synthetic input, so that the imports, the compiled kernels (numba's
cache loaded, or compiled on a first start) and the fitted fingerprint maps are ready, and no
client's first batch pays for them (issue 14: the first batch after a start took ~3 s).

The input is made for the source: for a venue, GetSensorData lines (a landmark press at the
frame's origin, a walking-like accelerometer at 50 Hz, gyroscope, orientation, barometer, and
WiFi / BLE lines from the venue's own transmitters, so that steps, kNN fixes and the venue EKF
all run), streamed in 1 s batches through the incremental path and finished (the batch
pipeline); for a model, typed records (IMU and two landmarks). What it reached is reported
(:func:`warm_up`'s ``status``; the service's ``/health``)."""

from __future__ import annotations

import math
import time
from typing import Any

from pocketnav.errors import InputError
from pocketnav.fusion.venue_ekf import FIX, STEP
from pocketnav.live.tracker import Tracker
from pocketnav.model import PositioningModel
from pocketnav.venue.model import Venue

WARM_S = 12.0
"""Seconds of synthetic input."""
STEP_HZ = 1.8
"""The synthetic walk's cadence, steps per second."""


def _venue_lines(venue: Venue, seconds: float) -> list[str]:
    """Synthetic GetSensorData lines for a venue, one text per second of input."""
    lat, lon = 0.0, 0.0
    if venue.frame is not None:
        la, lo, _ = venue.frame.to_geodetic(0.0, 0.0)
        lat, lon = float(la), float(lo)
    fp = venue.fingerprints
    tx = [] if fp is None else list(fp.transmitters)
    wifi = [t.split(":", 1)[1] for t in tx if t.startswith("wifi:")][:8]
    ble = [t.split(":", 1)[1] for t in tx if t.startswith("ble:")][:8]
    off = 1000.0  # SensorTs - AppTs
    out: list[list[str]] = [[] for _ in range(int(seconds))]
    for i in range(int(seconds * 50)):
        t = 1.0 + i / 50.0
        k = min(int(t - 1.0), len(out) - 1)
        az = 9.81 + 2.5 * math.sin(2 * math.pi * STEP_HZ * t)
        ax = 0.4 * math.sin(math.pi * STEP_HZ * t)
        out[k] += [f"ACCE;{t:.4f};{t + off:.4f};{ax:.5f};0.10000;{az:.5f};3",
                   f"GYRO;{t:.4f};{t + off:.4f};0.01000;-0.02000;0.00500;3",
                   f"AHRS;{t:.4f};{t + off:.4f};1.0;2.0;30.0;0.0;0.0;0.0;3"]
        if i % 5 == 0:
            out[k].append(f"PRES;{t:.4f};{t + off:.4f};1000.{i % 3:d};3")
        if i % 50 == 25:
            out[k] += [f"WIFI;{t:.4f};{t + off:.4f};ap;{b};2412;{-50 - j}"
                       for j, b in enumerate(wifi)]
            out[k] += [f"BLE4;{t:.4f};iBeacon;{m};{-60 - j};-59;1;{j + 1};uuid"
                       for j, m in enumerate(ble)]
    out[0].insert(0, f"POSI;1.5;1;{lat:.9f};{lon:.9f};0;0")
    return ["\n".join(b) for b in out]


def _model_records(seconds: float) -> list[list[dict[str, Any]]]:
    """Synthetic typed records for a model (IMU at 50 Hz with a swinging thigh's gyro, two
    landmarks), per second; the session starts at the origin heading east."""
    out: list[list[dict[str, Any]]] = [[] for _ in range(int(seconds))]
    for i in range(int(seconds * 50)):
        t = i / 50.0
        az = 9.81 + 2.5 * math.sin(2 * math.pi * STEP_HZ * t)
        swing = 2.0 * math.sin(math.pi * STEP_HZ * t)  # a thigh swinging at half the cadence
        out[min(int(t), len(out) - 1)].append(
            {"type": "imu", "t_s": t, "acc_mps2": [0.4 * math.sin(math.pi * STEP_HZ * t), 0.1, az],
             "gyr_radps": [swing, -0.02, 0.005]})
    out[0].insert(0, {"type": "landmark", "t_s": 0.0, "x_m": 0.0, "y_m": 0.0})
    out[-1].append({"type": "landmark", "t_s": seconds - 0.5, "x_m": 5.0, "y_m": 0.0})
    return out


def warm_up(source: Venue | PositioningModel, method: str,
            seconds: float = WARM_S) -> dict[str, Any]:
    """Run one tracker of ``method`` on synthetic input (module docstring); returns its
    ``status`` before the finish, whether it had an estimate, the finished venue track's steps
    and kNN fixes, and the seconds it took. Never
    raises for what the input could not reach (the service starts anyway)."""
    t0 = time.perf_counter()
    tr = Tracker(source, method, name="warm-up",
                 meta=None if isinstance(source, Venue) else {
                     "start_pose": {"x_m": 0.0, "y_m": 0.0, "heading_rad": 0.0}})
    status = "not run"
    try:
        if isinstance(source, Venue):
            for text in _venue_lines(source, seconds):
                tr.feed_lines(text)
        else:
            for recs in _model_records(seconds):
                tr.feed(recs)
        status = tr.status
        tr.finish()
        tr.track()
    except InputError as exc:
        status = f"{status}; then: {exc}"
    out: dict[str, Any] = {"status": status, "estimate": tr.estimate() is not None}
    if isinstance(source, Venue) and tr.estimate() is not None:
        ev = tr.events()
        out["steps"] = int((ev["kind"] == STEP).sum())
        out["fixes"] = int((ev["kind"] == FIX).sum())
    return out | {"seconds": time.perf_counter() - t0}
