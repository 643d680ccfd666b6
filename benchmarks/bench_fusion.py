"""Benchmark: the five methods on a simulated 1-hour session (IMU + phone and watch WiFi).

Target (issue 6): <= 3 s on one core after compilation, peak memory reported (target <= 300 MB).
Baseline measured in the same run: filterpy's ExtendedKalmanFilter loop for the EKF part on the same
inputs (both EKF methods), against our compiled batch EKF.

The 1-hour session is the replica's three paths and calibration walk simulated in memory and chained
in time (each walk starts 1 s after the previous ends; positions restart at each walk's start, which
is irrelevant for timing) until it lasts >= 3600 s. The model is calibrated on a separate calibration
walk.
"""

from __future__ import annotations

import resource
import time
import tracemalloc

import numpy as np

from pocketnav.records import ImuLog, WifiScans
from pocketnav.session import Session

from run import best_of


def _chain(sessions: list[Session], min_duration_s: float) -> Session:
    imu_t, imu_a, imu_g = [], [], []
    wifi: dict[str, list[tuple]] = {"phone": [], "watch": []}
    offset, scan_off = 0.0, {"phone": 0, "watch": 0}
    k = 0
    while True:
        s = sessions[k % len(sessions)]
        t0 = s.t_start_s
        shift = offset - t0
        imu_t.append(s.imu.t_s + shift)
        imu_a.append(s.imu.acc_b_mps2)
        imu_g.append(s.imu.gyr_b_radps)
        for d in ("phone", "watch"):
            w = s.wifi.get(d)
            if w is not None and len(w):
                wifi[d].append((w.t_s + shift, w.scan_id + scan_off[d], w.anchor_id, w.rss_dbm))
                scan_off[d] += int(w.scan_id.max()) + 1
        offset = s.t_end_s + shift + 1.0
        k += 1
        if offset >= min_duration_s:
            break
    first = sessions[0]
    imu = ImuLog(np.concatenate(imu_t), np.concatenate(imu_a), np.concatenate(imu_g))
    ws = {d: WifiScans(*(np.concatenate([p[i] for p in parts]) for i in range(4)), device=d)
          for d, parts in wifi.items() if parts}
    return Session(meta=dict(first.meta, name="chained-1h"), imu=imu, wifi=ws, anchors=first.anchors)


def _setup():
    from pocketnav.calibration import calibrate
    from pocketnav.sim import REPLICA, load_scenario, simulate_session

    sc = load_scenario(REPLICA)
    rng = np.random.default_rng(12345)
    calib = simulate_session(sc, "calibration", rng)
    model = calibrate([calib])
    walks = [simulate_session(sc, p, rng) for p in sc.path_names]
    return _chain(walks, 3600.0), model


_CACHE: dict = {}


def _measured() -> dict:
    """Setup once, then time the five methods, our EKF part and filterpy's EKF loop."""
    if _CACHE:
        return _CACHE
    from pocketnav.fusion.config import EkfConfig, FusionConfig
    from pocketnav.fusion.methods import METHODS, run_methods

    session, model = _setup()
    cfg = EkfConfig()
    fusion = FusionConfig(ekf=cfg)
    run_methods(session, model, METHODS, fusion)  # compile / warm up
    ours = best_of(lambda: run_methods(session, model, METHODS, fusion), repeat=3)
    res = run_methods(session, model, METHODS, fusion)
    # peak traced (Python + numpy) memory of one run, and the process's max RSS (incl. setup)
    tracemalloc.start()
    run_methods(session, model, METHODS, fusion)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    maxrss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    base_s, agree = _filterpy_ekf(res, cfg)
    ekf_only = best_of(lambda: [_our_ekf(res, cfg, m) for m in ("ekf-phone", "ekf-smart")], repeat=3)
    _CACHE.update({
        "ours": ours, "ekf_only": ekf_only, "filterpy": base_s, "agree": agree, "peak_mb": peak / 2**20,
        "maxrss_mb": maxrss_mb, "session_s": session.t_end_s - session.t_start_s,
        "epochs": len(res.tracks["imu"]), "imu_samples": len(session.imu),
        "rss_rows": {d: len(w) for d, w in session.wifi.items()},
    })
    return _CACHE


def bench_five_methods_1h() -> dict:
    m = _measured()
    base = m["ours"] - m["ekf_only"] + m["filterpy"]
    return {
        "name": "bench_fusion.five_methods_1h", "ours_s": m["ours"],
        "baseline": "same five methods, EKF part by filterpy's EKF loop", "baseline_s": base,
        "target": "<= 3 s, peak <= 300 MB", "met": bool(m["ours"] <= 3.0 and m["peak_mb"] <= 300.0),
        "session_s": m["session_s"], "epochs": m["epochs"], "imu_samples": m["imu_samples"],
        "rss_rows": m["rss_rows"], "peak_tracemalloc_mb": m["peak_mb"],
        "process_maxrss_mb_incl_setup": m["maxrss_mb"],
    }


def bench_ekf_part_1h() -> dict:
    m = _measured()
    return {
        "name": "bench_fusion.ekf_part_1h", "ours_s": m["ekf_only"],
        "baseline": "filterpy ExtendedKalmanFilter loop, same model and inputs", "baseline_s": m["filterpy"],
        "target": "faster than filterpy, same answers (< 1e-9 m)",
        "met": bool(m["ekf_only"] < m["filterpy"] and m["agree"] < 1e-9),
        "max_abs_diff_m": m["agree"], "epochs_x_methods": 2 * m["epochs"],
    }


def _our_ekf(res, cfg, name):
    from pocketnav.fusion.methods import filter_track

    return filter_track(res.inputs, name, cfg)


def _filterpy_ekf(res, cfg) -> tuple[float, float]:
    from pocketnav.fusion.ekf import measurement_arrays
    from pocketnav.fusion.filterpy_models import run_filterpy_ekf
    from pocketnav.fusion.methods import usable_fixes

    inp = res.inputs
    x0 = np.array([inp.start_pose[0], inp.start_pose[1], 0.0, inp.start_pose[2]])
    args = {}
    for name in ("ekf-phone", "ekf-smart"):
        fx = inp.fixes["wls-phone" if name == "ekf-phone" else "wls-smart"]
        args[name] = measurement_arrays(usable_fixes(fx), inp.v_mps, inp.heading_rad, cfg,
                                        fx.cov_m2)
    t0 = time.perf_counter()
    ref = {m: run_filterpy_ekf(x0, cfg, inp.t0_s, inp.t_s, *args[m]) for m in args}
    base_s = time.perf_counter() - t0
    diff = max(float(np.max(np.abs(ref[m] - res.tracks[m].xy_m))) for m in ref)
    return base_s, diff


BENCHMARKS = [bench_five_methods_1h, bench_ekf_part_1h]
