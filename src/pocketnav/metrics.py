"""Error statistics, one implementation and one key set for every user (evaluation, the
validations, the studies, tuning).

Errors are horizontal position (or range) errors in m. Statistics (:func:`error_stats`, keys
:data:`STAT_KEYS`): RMSE ``sqrt(mean(e^2))`` (the paper's Table 1), the 90th percentile (Table 2),
the 75th percentile (the indoor-positioning competitions' metric), mean, median, CE95 (95th
percentile, ISO/IEC 18305), max and the count ``n``; percentiles use linear interpolation between
order statistics (``numpy.percentile`` default).

Improvement percentages (the paper's text quotes them for RMSE): ``100 * (1 - rmse_a / rmse_b)``
for a = WLS-smart vs b = WLS-phone, EKF-smart vs EKF-phone, EKF-smart vs IMU; the same on p90 is
reported alongside.

Anchor statistics (the paper's Figure 4, :func:`anchor_stats`): the distinct anchors heard per 1 s
epoch by the phone alone and by phone + watch (:func:`pocketnav.epochs.distinct_anchors_per_epoch`),
their histograms, the share of epochs with >= 3 anchors, and the extra measurements the watch
brings, counted as distinct (epoch, anchor) pairs: ``100 * (pairs(phone + watch) / pairs(phone) - 1)``.

Competition scoring (:func:`landmark_errors`, :func:`competition_score`), as the IPIN indoor
localisation competitions score a track (IPIN 2023 Track 3 technical annex): at each landmark press
the estimate is the latest one at or before the press (causal), the error is the horizontal error
plus ``floor_penalty_m`` (15 m) per floor of error, and the score is the 75th percentile of those
errors computed as MATLAB's ``quantile`` does (``numpy`` ``method="hazen"``). Reported with it: CEP50
and CEP95 (hazen 50th / 95th percentiles of the horizontal error alone), the floor hit rate, and
the count. Landmarks used to start the track are not scored; a landmark before the first estimate
has no error and is counted in ``n_missing``.

Filter consistency (:func:`nis_summary`): the sum of NIS over the sum of degrees of freedom (1 when
Q and R match the errors) and the share of updates above the chi-square 95 % point (0.05 when
consistent).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.epochs import EPOCH_S, distinct_anchors_per_epoch, histogram, n_epochs
from pocketnav.records import Trajectory
from pocketnav.session import Session

FloatArray = NDArray[np.float64]

IMPROVEMENTS = (("wls-smart", "wls-phone"), ("ekf-smart", "ekf-phone"), ("ekf-smart", "imu"))
"""(better, baseline) pairs whose improvement percentages the paper quotes."""

STAT_KEYS = ("rmse_m", "p90_m", "p75_m", "mean_m", "median_m", "ce95_m", "max_m", "n")
"""The keys of :func:`error_stats`."""


def rmse(diff_m: ArrayLike) -> float:
    """Root mean square of the norms of position differences ``(n, 2)`` (NaN rows ignored), m."""
    d = np.asarray(diff_m, dtype=float)
    return float(np.sqrt(np.nanmean(np.sum(d * d, axis=1))))


def error_stats(err_m: ArrayLike) -> dict[str, Any]:
    """Statistics of a set of position errors (NaN entries ignored), m.

    Returns
    -------
    dict
        ``rmse_m, p90_m, p75_m, mean_m, median_m, ce95_m, max_m`` (None when there is no error
        value) and ``n`` (the number of finite errors).
    """
    e = np.asarray(err_m, dtype=float).reshape(-1)
    e = e[np.isfinite(e)]
    if e.size == 0:
        return {k: (0 if k == "n" else None) for k in STAT_KEYS}
    p75, p90, p95 = np.percentile(e, [75, 90, 95])
    return {
        "rmse_m": float(np.sqrt(np.mean(e * e))),
        "p90_m": float(p90),
        "p75_m": float(p75),
        "mean_m": float(np.mean(e)),
        "median_m": float(np.median(e)),
        "ce95_m": float(p95),
        "max_m": float(np.max(e)),
        "n": int(e.size),
    }


def track_errors(track: Trajectory, ref_xy_m: FloatArray) -> FloatArray:
    """Per-epoch error of ``track`` against reference positions at the track's epochs (NaN where
    either is missing), m."""
    d = track.xy_m - ref_xy_m
    return np.hypot(d[:, 0], d[:, 1])


def error_cdf(err_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Empirical CDF: the sorted finite errors and, for the i-th of them, ``i / n`` (so for tied
    values only the last of the ties carries ``P(e <= value)``; drawn as a step, that is the CDF)."""
    e = np.sort(np.asarray(err_m, dtype=float)[np.isfinite(err_m)])
    return e, np.arange(1, e.size + 1) / max(e.size, 1)


def improvement_pct(better: float | None, baseline: float | None) -> float | None:
    """``100 * (1 - better / baseline)``; None when either is missing or the baseline is 0."""
    if better is None or baseline is None or baseline == 0:
        return None
    return float(100.0 * (1.0 - better / baseline))


def anchor_stats(session: Session, epoch_s: float = EPOCH_S) -> dict[str, Any]:
    """Distinct anchors per epoch, phone alone and phone + watch (the paper's Figure 4), and the
    watch's extra measurements.

    ``extra_measurements_pct`` is the paper's "increase in the number of measurements" that the
    second receiver brings (Correa et al. 2016: 35 / 25 / 28 % on Paths 1-3): every RSS reading
    of an anchor by a device is a measurement, so the increase is
    ``100 (N_phone + N_watch - N_phone) / N_phone = 100 N_watch / N_phone`` with ``N`` the
    devices' RSS rows. ``extra_anchor_epoch_pairs_pct`` is the other count sometimes quoted: the
    increase in distinct (anchor, epoch) pairs, ``100 (pairs_combined / pairs_phone - 1)``, which is
    smaller because a watch reading of an anchor the phone also heard in that epoch adds no pair.
    """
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
        "extra_measurements_pct": (100.0 * rows.get("watch", 0) / rows["phone"])
        if rows.get("phone") else None,
        "extra_anchor_epoch_pairs_pct": (100.0 * (pairs_both / pairs_phone - 1.0))
        if pairs_phone else None,
        "rss_rows": rows,
    }


def nis_summary(nis: ArrayLike, dof: ArrayLike) -> dict[str, float | None]:
    """Filter consistency from the per-epoch NIS: ``sum(NIS) / sum(dof)`` (1 for a consistent
    filter) and the share of updates whose NIS exceeds its chi-square 95 % point (0.05 expected)."""
    from scipy.stats import chi2  # imported on use: loading scipy.stats costs ~0.5 s per command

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


FLOOR_PENALTY_M = 15.0
"""The competitions' penalty per floor of error, m."""


def landmark_errors(t_est_s: ArrayLike, xy_est_m: ArrayLike, floor_est: ArrayLike | None,
                    t_lm_s: ArrayLike, xy_lm_m: ArrayLike, floor_lm: ArrayLike | None = None,
                    skip: int = 1, floor_penalty_m: float = FLOOR_PENALTY_M) -> dict[str, Any]:
    """Per-landmark errors of a track, scored causally (see the module docstring).

    Parameters
    ----------
    t_est_s : (n,) float
        Times of the estimates, non-decreasing, s.
    xy_est_m : (n, 2) float
        Estimated positions (NaN rows are not estimates).
    floor_est : (n,) int or None
        Estimated floor; None: the track has no floor (every landmark's floor is taken as hit when
        ``floor_lm`` is None too, else as floor 0).
    t_lm_s : (L,) float
        Landmark press times, s.
    xy_lm_m : (L, 2) float
        Landmark positions.
    floor_lm : (L,) int or None
        Landmark floors (None: one floor).
    skip : int
        The first ``skip`` landmarks started the track and are not scored.

    Returns
    -------
    dict
        ``t_s``, ``horizontal_m``, ``floor_error``, ``error_m`` (arrays over the scored landmarks,
        NaN where no estimate precedes the press) and ``n_missing``.
    """
    t = np.asarray(t_est_s, dtype=float).reshape(-1)
    xy = np.asarray(xy_est_m, dtype=float).reshape(-1, 2)
    if len(t) != len(xy) or np.any(np.diff(t) < 0):
        raise ValueError("landmark_errors: estimate times must be non-decreasing, one per position")
    ok = np.all(np.isfinite(xy), axis=1)
    t, xy = t[ok], xy[ok]
    fl = None if floor_est is None else np.asarray(floor_est, dtype=float).reshape(-1)[ok]
    tl = np.asarray(t_lm_s, dtype=float).reshape(-1)[skip:]
    pl = np.asarray(xy_lm_m, dtype=float).reshape(-1, 2)[skip:]
    fll = np.zeros(len(tl)) if floor_lm is None else \
        np.asarray(floor_lm, dtype=float).reshape(-1)[skip:]
    k = np.searchsorted(t, tl, side="right") - 1  # latest estimate at or before each press
    have = k >= 0
    kk = np.where(have, k, 0)
    hor = np.where(have, np.hypot(*(xy[kk] - pl).T) if len(t) else np.nan, np.nan)
    fl_k = np.round(fl[kk]) if fl is not None and len(t) else np.zeros(len(tl))  # no floor: 0
    ferr = np.where(have, np.abs(fl_k - fll), np.nan)
    return {"t_s": tl, "horizontal_m": hor, "floor_error": ferr,
            "error_m": hor + floor_penalty_m * ferr, "n_missing": int(np.sum(~have))}


def competition_score(errors: dict[str, Any] | list[dict[str, Any]]) -> dict[str, Any]:
    """The competition's statistics of :func:`landmark_errors` (one trial or several pooled):
    ``p75_m`` (the score), ``cep50_m``, ``cep95_m``, ``floor_hit``, ``n_points``, ``n_missing``
    (None where there is no scored landmark)."""
    parts = [errors] if isinstance(errors, dict) else list(errors)

    def pooled(key: str) -> FloatArray:
        return np.concatenate([np.zeros(0)] + [np.asarray(p[key], dtype=float) for p in parts])

    e, h, f = pooled("error_m"), pooled("horizontal_m"), pooled("floor_error")
    ok = np.isfinite(e)
    n_missing = int(sum(p["n_missing"] for p in parts))
    if not ok.any():
        return {"p75_m": None, "cep50_m": None, "cep95_m": None, "floor_hit": None, "n_points": 0,
                "n_missing": n_missing}
    return {"p75_m": float(np.percentile(e[ok], 75, method="hazen")),
            "cep50_m": float(np.percentile(h[ok], 50, method="hazen")),
            "cep95_m": float(np.percentile(h[ok], 95, method="hazen")),
            "floor_hit": float(np.mean(f[ok] == 0)), "n_points": int(ok.sum()),
            "n_missing": n_missing}
