"""Evaluation as in the paper: the landmark reference path, per-epoch errors and their statistics.

Reference path (Correa et al. 2016, Section 6): the walker presses a button at each landmark; between
two consecutive presses ``(t_i, p_i)`` and ``(t_{i+1}, p_{i+1})`` the walker is assumed to move at
constant speed along the straight segment, so the reference position at ``t`` is::

    p_ref(t) = p_i + (t - t_i) / (t_{i+1} - t_i) * (p_{i+1} - p_i),      t_i <= t <= t_{i+1}

and it is undefined outside ``[t_first, t_last]``. The error of a method at epoch ``k`` is
``e_k = |p_hat(t_k) - p_ref(t_k)|`` (2-D Euclidean, m) over the epochs inside ``[t_first, t_last]``
where the method has a position (WLS methods have none in epochs without a fix: those epochs are
excluded from that method's statistics and counted as ``n_no_fix``; the availability is reported
as ``fix_share``).

Statistics of the errors (m): RMSE ``sqrt(mean(e^2))`` (the paper's Table 1), the 90th percentile
(Table 2), mean, median, the 75th percentile (the indoor-positioning competitions' metric), CE95
(95th percentile of the horizontal error, ISO/IEC 18305), max; percentiles use linear interpolation
between order statistics (``numpy.percentile`` default).

Improvement percentages (the paper's text quotes them for RMSE): ``100 * (1 - rmse_a / rmse_b)``
for a = WLS-smart vs b = WLS-phone, EKF-smart vs EKF-phone, EKF-smart vs IMU; the same on p90 is
reported alongside.

Anchor statistics (the paper's Figure 4): the distinct anchors heard per 1 s epoch by the phone
alone and by phone + watch (:func:`pocketnav.epochs.distinct_anchors_per_epoch`), their histograms,
the share of epochs with >= 3 anchors, and the extra measurements the watch brings, counted as
distinct (epoch, anchor) pairs: ``100 * (pairs(phone + watch) / pairs(phone) - 1)``.

EKF tracks also get a consistency summary of their normalised innovations (``nis``: sum of NIS over
sum of degrees of freedom, 1 when Q and R match the errors; share of updates above the chi-square
95 % point, 0.05 when consistent).

When the session has exact (simulated) truth, the same statistics are computed against the truth
(interpolated at the epoch times), and the landmark reference's own error against the truth.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.epochs import EPOCH_S, distinct_anchors_per_epoch, histogram, n_epochs
from pocketnav.errors import InputError
from pocketnav.records import Landmarks, Trajectory
from pocketnav.session import Session

FloatArray = NDArray[np.float64]

METHODS = ("imu", "wls-phone", "ekf-phone", "wls-smart", "ekf-smart")
"""The paper's five methods, in its order."""

IMPROVEMENTS = (("wls-smart", "wls-phone"), ("ekf-smart", "ekf-phone"), ("ekf-smart", "imu"))
"""(better, baseline) pairs whose improvement percentages the paper quotes."""

STAT_KEYS = ("rmse_m", "p90_m", "p75_m", "mean_m", "median_m", "ce95_m", "max_m", "n_epochs")


def reference_positions(landmarks: Landmarks, t_s: ArrayLike) -> FloatArray:
    """Landmark reference position at each time (constant speed between consecutive presses).

    Parameters
    ----------
    landmarks : Landmarks
        At least two presses.
    t_s : (n,) float
        Query times, s.

    Returns
    -------
    (n, 2) float
        Reference ``(x_m, y_m)``; NaN rows outside ``[first press, last press]``.
    """
    if landmarks is None or len(landmarks) < 2:
        raise InputError("the landmark reference path needs at least two landmark presses")
    t = np.asarray(t_s, dtype=float).reshape(-1)
    x = np.interp(t, landmarks.t_s, landmarks.x_m)
    y = np.interp(t, landmarks.t_s, landmarks.y_m)
    out = np.column_stack([x, y])
    out[(t < landmarks.t_s[0]) | (t > landmarks.t_s[-1])] = np.nan
    return out


def truth_positions(truth: Trajectory, t_s: ArrayLike) -> FloatArray:
    """Exact position (linear interpolation of the per-sample truth) at each time; NaN outside."""
    t = np.asarray(t_s, dtype=float).reshape(-1)
    out = np.column_stack([np.interp(t, truth.t_s, truth.x_m), np.interp(t, truth.t_s, truth.y_m)])
    out[(t < truth.t_s[0]) | (t > truth.t_s[-1])] = np.nan
    return out


def error_stats(err_m: ArrayLike) -> dict[str, Any]:
    """Statistics of a set of position errors (NaN entries ignored), m.

    Returns
    -------
    dict
        ``rmse_m, p90_m, p75_m, mean_m, median_m, ce95_m, max_m`` (None when there is no error
        value) and ``n_epochs``.
    """
    e = np.asarray(err_m, dtype=float).reshape(-1)
    e = e[np.isfinite(e)]
    if e.size == 0:
        return {k: (0 if k == "n_epochs" else None) for k in STAT_KEYS}
    p75, p90, p95 = np.percentile(e, [75, 90, 95])
    return {
        "rmse_m": float(np.sqrt(np.mean(e * e))),
        "p90_m": float(p90),
        "p75_m": float(p75),
        "mean_m": float(np.mean(e)),
        "median_m": float(np.median(e)),
        "ce95_m": float(p95),
        "max_m": float(np.max(e)),
        "n_epochs": int(e.size),
    }


def track_errors(track: Trajectory, ref_xy_m: FloatArray) -> FloatArray:
    """Per-epoch error of ``track`` against reference positions at the track's epochs (NaN where
    either is missing), m."""
    d = track.xy_m - ref_xy_m
    return np.hypot(d[:, 0], d[:, 1])


def error_cdf(err_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Empirical CDF: sorted finite errors and ``P(e <= value)`` for each."""
    e = np.sort(np.asarray(err_m, dtype=float)[np.isfinite(err_m)])
    return e, np.arange(1, e.size + 1) / max(e.size, 1)


def improvement_pct(better: float | None, baseline: float | None) -> float | None:
    """``100 * (1 - better / baseline)``; None when either is missing or the baseline is 0."""
    if better is None or baseline is None or baseline == 0:
        return None
    return float(100.0 * (1.0 - better / baseline))


def anchor_stats(session: Session, epoch_s: float = EPOCH_S) -> dict[str, Any]:
    """Distinct anchors per epoch, phone alone and phone + watch (the paper's Figure 4)."""
    t0, t1 = session.t_start_s, session.t_end_s
    n = n_epochs(t0, t1, epoch_s)
    phone = [session.wifi["phone"]] if "phone" in session.wifi else []
    both = phone + ([session.wifi["watch"]] if "watch" in session.wifi else [])
    c_phone = distinct_anchors_per_epoch(phone, t0, n, epoch_s)
    c_both = distinct_anchors_per_epoch(both, t0, n, epoch_s)
    pairs_phone, pairs_both = int(c_phone.sum()), int(c_both.sum())
    rows = {d: len(w) for d, w in session.wifi.items()}
    return {
        "phone_ge3_share": float(np.mean(c_phone >= 3)),
        "combined_ge3_share": float(np.mean(c_both >= 3)),
        "phone_hist": histogram(c_phone),
        "combined_hist": histogram(c_both),
        "n_epochs": int(n),
        "epoch_s": float(epoch_s),
        "anchor_epoch_pairs_phone": pairs_phone,
        "anchor_epoch_pairs_combined": pairs_both,
        "extra_measurements_pct": (100.0 * (pairs_both / pairs_phone - 1.0)) if pairs_phone else None,
        "rss_rows": rows,
    }


def evaluate_tracks(
    session: Session, tracks: Mapping[str, Trajectory], epoch_s: float = EPOCH_S,
) -> dict[str, Any]:
    """Errors and statistics of each method's track on one session.

    Parameters
    ----------
    session : Session
        Needs landmarks (>= 2 presses); truth is used when present.
    tracks : mapping name -> Trajectory
        Each method's track on the session's epoch grid.

    Returns
    -------
    dict
        JSON-ready: ``methods`` (stats against the landmark reference, plus ``fix_share`` and
        ``n_no_fix``), ``anchors``, ``improvements_pct``, ``reference`` (landmark count, time span,
        length), and when truth exists ``methods_vs_truth`` and ``reference_vs_truth``.
    """
    lm = session.landmarks
    if lm is None or len(lm) < 2:
        raise InputError("evaluation needs the session's landmark presses (at least two)",
                         session.path)
    out: dict[str, Any] = {"methods": {}}
    truth = session.truth
    if truth is not None:
        out["methods_vs_truth"] = {}
    for name, tr in tracks.items():
        inside = (tr.t_s >= lm.t_s[0]) & (tr.t_s <= lm.t_s[-1])
        ref = reference_positions(lm, tr.t_s)
        e = track_errors(tr, ref)
        st = error_stats(e[inside])
        n_in = int(inside.sum())
        have = int(np.sum(inside & tr.has_fix))
        st["fix_share"] = (have / n_in) if n_in else None
        st["n_no_fix"] = n_in - have
        if "nis" in tr.extra and "nis_dof" in tr.extra:
            st["nis"] = nis_summary(tr.extra["nis"], tr.extra["nis_dof"])
        out["methods"][name] = st
        if truth is not None:
            et = track_errors(tr, truth_positions(truth, tr.t_s))
            out["methods_vs_truth"][name] = error_stats(et[inside])
    seg = np.hypot(np.diff(lm.x_m), np.diff(lm.y_m))
    out["reference"] = {"n_landmarks": len(lm), "t_first_s": float(lm.t_s[0]),
                        "t_last_s": float(lm.t_s[-1]), "length_m": float(seg.sum())}
    if truth is not None:
        t0 = session.t_start_s
        te = t0 + epoch_s * (np.arange(n_epochs(t0, session.t_end_s, epoch_s)) + 1.0)
        te = te[(te >= lm.t_s[0]) & (te <= lm.t_s[-1])]
        d = reference_positions(lm, te) - truth_positions(truth, te)
        out["reference_vs_truth"] = error_stats(np.hypot(d[:, 0], d[:, 1]))
    out["anchors"] = anchor_stats(session, epoch_s)
    out["improvements_pct"] = improvements(out["methods"])
    return out


def nis_summary(nis: ArrayLike, dof: ArrayLike) -> dict[str, float | None]:
    """Filter consistency from the per-epoch NIS: ``sum(NIS) / sum(dof)`` (1 for a consistent
    filter) and the share of updates whose NIS exceeds its chi-square 95 % point (0.05 expected)."""
    from scipy.stats import chi2

    e = np.asarray(nis, dtype=float)
    d = np.asarray(dof, dtype=float)
    ok = np.isfinite(e) & (d > 0)
    if not ok.any():
        return {"mean_per_dof": None, "share_above_chi2_95": None, "n_updates": 0}
    return {"mean_per_dof": float(e[ok].sum() / d[ok].sum()),
            "share_above_chi2_95": float(np.mean(e[ok] > chi2.ppf(0.95, d[ok]))),
            "n_updates": int(ok.sum())}


def improvements(methods: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, float | None]]:
    """The paper's improvement percentages from per-method stats (RMSE-based, and p90-based)."""
    out: dict[str, dict[str, float | None]] = {}
    for a, b in IMPROVEMENTS:
        if a in methods and b in methods:
            out[f"{a}_vs_{b}"] = {
                "rmse": improvement_pct(methods[a].get("rmse_m"), methods[b].get("rmse_m")),
                "p90": improvement_pct(methods[a].get("p90_m"), methods[b].get("p90_m")),
            }
    return out


def evaluate_session(
    session_path: str | Path, model_path: str | Path | None, out_dir: str | Path,
    ekf_config: str | Path | None = None, report: bool = True,
    load: Callable[[Path], Session] | None = None,
) -> dict[str, Any]:
    """``pocketnav evaluate``: the five methods on one session, evaluated; writes ``out_dir``.

    ``out_dir`` (replaced atomically) receives ``metrics.json`` (the schema of
    :func:`evaluate_tracks` plus ``version``, ``config``, ``inputs``, ``notes``), one
    ``track_<method>.csv`` per method and, with ``report``, ``report.html`` / ``report.md``.
    """
    from pocketnav import __version__
    from pocketnav.csvio import atomic_dir
    from pocketnav.fusion.io import load_ekf_configs, load_tc_config, write_track_csv
    from pocketnav.fusion.methods import (
        ALL_METHODS,
        EXTRA_METHODS,
        filter_method,
        run_methods,
        tc_config_of,
    )
    from pocketnav.session import read_session

    cfg, cfg_hb = load_ekf_configs(ekf_config)
    session_path = Path(session_path)
    s = (load or read_session)(session_path)
    if s.landmarks is None or len(s.landmarks) < 2:
        raise InputError("evaluation needs landmark presses (landmarks.csv with >= 2 rows)",
                         session_path)
    model = None
    if model_path is not None:
        from pocketnav.model import load_model

        model = load_model(model_path)
    cfg_tc = load_tc_config(ekf_config) or tc_config_of(model)
    configs = {"ekf": cfg, "ekf_hb": cfg_hb, "ekf_tc": cfg_tc}
    res = run_methods(s, model, ALL_METHODS, cfg, config_hb=cfg_hb, config_tc=cfg_tc)
    metrics = evaluate_tracks(s, {k: v for k, v in res.tracks.items() if k in METHODS})
    extra = {k: v for k, v in res.tracks.items() if k in EXTRA_METHODS}
    if extra:
        metrics["beyond_paper"] = {"methods": evaluate_tracks(s, extra)["methods"]}
    inputs = {"session": str(session_path), "model": None if model_path is None else str(model_path),
              "ekf_config": None if ekf_config is None else str(ekf_config)}
    metrics.update({"version": __version__,
                    "config": {k: c.to_dict() for k, c in configs.items()}, "inputs": inputs,
                    "notes": res.notes, "seed": (s.meta.get("simulated") or {}).get("seed")})
    with atomic_dir(out_dir, overwrite=True) as tmp:
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        for m, tr in res.tracks.items():
            write_track_csv(tmp / f"track_{m}.csv", tr, {
                "pocketnav": __version__, "method": m, "inputs": inputs,
                "config": configs[filter_method(m).config_key].to_dict() if m.startswith("ekf")
                else None})
        if report:
            from pocketnav.report import PathRun, write_report

            write_report(tmp, {s.name: PathRun(s.name, s, res.tracks, metrics, res.notes)},
                         {"paths": {s.name: metrics}, "version": __version__,
                          "seed": metrics["seed"], "config": metrics["config"], "inputs": inputs},
                         title=f"pocketnav evaluation of {s.name}")
    return metrics
