"""Benchmark: the tightly-coupled EKF (``ekf-phone-tc``, ``ekf-smart-tc``, ``ekf-smart-pl-tc``) on a simulated 1-hour
session (the chained replica walks of ``bench_fusion``).

Ours: :func:`pocketnav.fusion.ekf_tc.tc_track` for the three methods (the compiled batch filter) on
ranges prepared once by :func:`pocketnav.rss.ranges.epoch_ranges` (the ranging is timed
separately). Baseline measured in the same run: the filterpy reference
(:func:`pocketnav.fusion.filterpy_models.run_filterpy_tc`) on the same inputs; both must agree
to 1e-9 m.

``bench_tc_ekf_range_bias_1h``: the same with the per-anchor range-bias states on
(``TcEkfConfig(range_bias_sigma_m=2, range_bias_tau_s=30)``, 5 + 14 states), ``ekf-smart-pl-tc``
only.
"""

from __future__ import annotations

import time

import numpy as np

from run import best_of

_CACHE: dict = {}


def _measured() -> dict:
    if _CACHE:
        return _CACHE
    from bench_fusion import _setup
    from pocketnav.fusion.config import TcEkfConfig
    from pocketnav.fusion.ekf_tc import tc_track
    from pocketnav.fusion.filterpy_models import run_filterpy_tc
    from pocketnav.fusion.methods import TABLE, method_names, prepare_inputs
    from pocketnav.rss.ranges import epoch_ranges

    RANGES_OF = {m: TABLE[m].wls for m in method_names(filter="tight", smoother="none")}
    session, model = _setup()
    inp = prepare_inputs(session, model, ["imu"], strict=True)
    cfg = TcEkfConfig()
    rg = {m: epoch_ranges(session, model, w) for m, w in RANGES_OF.items()}
    ranging_s = best_of(lambda: [epoch_ranges(session, model, w) for w in RANGES_OF.values()],
                        repeat=1)
    tracks = {m: tc_track(inp, rg[m], m, cfg)[0] for m in rg}  # compile / warm up
    ours = best_of(lambda: [tc_track(inp, rg[m], m, cfg) for m in rg], repeat=3)
    x0 = np.array([inp.start_pose[0], inp.start_pose[1], 0.0, inp.start_pose[2]])
    t0 = time.perf_counter()
    ref = {m: run_filterpy_tc(x0, cfg, inp.t0_s, inp.t_s, inp.v_mps, inp.heading_rad, r.offsets,
                              r.anchor_xy_m, r.d_m, r.sigma_m) for m, r in rg.items()}
    base_s = time.perf_counter() - t0
    diff = max(float(np.max(np.abs(ref[m] - tracks[m].xy_m))) for m in rg)
    _CACHE.update({"ours": ours, "filterpy": base_s, "agree": diff, "ranging_s": ranging_s,
                   "epochs": len(inp.t_s), "ranges": {m: len(r) for m, r in rg.items()},
                   "session_s": session.t_end_s - session.t_start_s})
    return _CACHE


def bench_tc_ekf_1h() -> dict:
    m = _measured()
    return {
        "name": "bench_fusion_tc.tc_ekf_1h", "ours_s": m["ours"],
        "baseline": "filterpy ExtendedKalmanFilter loop (pocketnav.fusion.filterpy_models.run_filterpy_tc), "
                    "same model and inputs", "baseline_s": m["filterpy"],
        "target": "<= 0.5 s for the three TC methods on 1 h, faster than filterpy, same answers (< 1e-9 m)",
        "met": bool(m["ours"] <= 0.5 and m["ours"] < m["filterpy"] and m["agree"] < 1e-9),
        "max_abs_diff_m": m["agree"], "epochs": m["epochs"], "ranges": m["ranges"],
        "session_s": m["session_s"], "ranging_both_methods_s": m["ranging_s"],
    }


_CACHE_RB: dict = {}


def bench_tc_ekf_range_bias_1h() -> dict:
    if not _CACHE_RB:
        from bench_fusion import _setup
        from pocketnav.fusion.config import TcEkfConfig
        from pocketnav.fusion.ekf_tc import tc_track
        from pocketnav.fusion.filterpy_models import run_filterpy_tc
        from pocketnav.fusion.methods import prepare_inputs
        from pocketnav.rss.ranges import epoch_ranges

        session, model = _setup()
        inp = prepare_inputs(session, model, ["imu"], strict=True)
        cfg = TcEkfConfig(range_bias_sigma_m=2.0, range_bias_tau_s=30.0)
        rg = epoch_ranges(session, model, "wls-smart-pl")
        tr, run = tc_track(inp, rg, "ekf-smart-pl-tc", cfg)  # compile / warm up
        ours = best_of(lambda: tc_track(inp, rg, "ekf-smart-pl-tc", cfg), repeat=3)
        x0 = np.array([inp.start_pose[0], inp.start_pose[1], 0.0, inp.start_pose[2]])
        t0 = time.perf_counter()
        ref = run_filterpy_tc(x0, cfg, inp.t0_s, inp.t_s, inp.v_mps, inp.heading_rad, rg.offsets,
                              rg.anchor_xy_m, rg.d_m, rg.sigma_m, rg.anchor, run.x.shape[1] - 5)
        base_s = time.perf_counter() - t0
        _CACHE_RB.update({"ours": ours, "filterpy": base_s, "states": run.x.shape[1],
                          "agree": float(np.max(np.abs(ref - tr.xy_m))), "ranges": len(rg),
                          "epochs": len(inp.t_s)})
    m = _CACHE_RB
    return {
        "name": "bench_fusion_tc.tc_ekf_range_bias_1h", "ours_s": m["ours"],
        "baseline": "filterpy ExtendedKalmanFilter loop with the range-bias states "
                    "(pocketnav.fusion.filterpy_models.run_filterpy_tc), same model and inputs",
        "baseline_s": m["filterpy"],
        "target": "<= 0.5 s for ekf-smart-pl-tc with range biases on 1 h, faster than filterpy, "
                  "same answers (< 1e-9 m)",
        "met": bool(m["ours"] <= 0.5 and m["ours"] < m["filterpy"] and m["agree"] < 1e-9),
        "max_abs_diff_m": m["agree"], "states": m["states"], "epochs": m["epochs"],
        "ranges": m["ranges"],
    }


BENCHMARKS = [bench_tc_ekf_1h, bench_tc_ekf_range_bias_1h]
