"""Realism checks: the same statistics computed on simulated and on real recordings.

Radio (:func:`radio_statistics`)
    Fit of the log-distance model ``P = P0 - 10 alpha log10(d) + X`` with
    :class:`pocketnav.rss.PathLossModel` (the project's own fitting code) to (true distance, RSS)
    pairs, plus the RSS range. :func:`session_radio_pairs` makes the pairs from a simulated session
    (truth position at each measurement), :func:`rtt_hku_pairs` from the real ``rtt_hku`` scene
    (``clean_data/dataset_<scene>.csv``: ``real_dis``, ``RSS``).

Gait (:func:`gait_statistics`)
    On a walking segment of a pocket IMU log, resampled to 100 Hz:

    - the swing axis = the principal axis of the (mean-removed) gyroscope vectors (the thigh swings
      about one axis), the swing rate = the gyro projected on it;
    - the swing angle = the band-passed (0.3-6 Hz) integral of the swing rate; its peak-to-peak per
      cycle (between consecutive maxima, at least 0.6 s apart) gives the thigh pitch amplitude
      (median over the cycles);
    - cadence = 2 / (median interval between consecutive swing-angle maxima) (one thigh cycle per
      stride = two steps), steps/s; also the dominant frequency of the swing rate's spectrum in
      0.5-1.6 Hz (``stride_peak_hz``);
    - gyroscope spectrum (Welch PSD of the swing rate): shares of the power (up to 15 Hz) in the
      bands 0-0.5 (turns, drift), 0.5-1.5 (stride fundamental), 1.5-3, 3-6, 6-15 Hz (harmonics,
      heel-strike transients); the swing rate's 99th percentile and the gyro RMS;
    - the accelerometer's walking specific force: RMS of ``|f| - g`` over the samples
      (``acc_excess_rms_mps2``: how hard the pocket accelerates; NaN without an accelerometer).

    Placement-independent (no assumption on how the phone sits in the pocket).
"""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, find_peaks, sosfiltfilt, welch

from pocketnav.errors import InputError
from pocketnav.frames import GRAVITY_MPS2
from pocketnav.records import ImuLog
from pocketnav.session import Session

FloatArray = NDArray[np.float64]
GAIT_RATE_HZ = 100.0
BANDS_HZ = ((0.0, 0.5), (0.5, 1.5), (1.5, 3.0), (3.0, 6.0), (6.0, 15.0))


# --------------------------------------------------------------------------------------- radio


def radio_statistics(d_m: FloatArray, rss_dbm: FloatArray) -> dict[str, Any]:
    """Log-distance fit and RSS range of (distance, RSS) pairs (JSON-ready).

    Returns
    -------
    dict
        ``p0_dbm, alpha, sigma_db, n, rss_min_dbm, rss_p5_dbm, rss_median_dbm, rss_p95_dbm,
        rss_max_dbm, d_median_m, d_max_m``.
    """
    from pocketnav.rss import PathLossModel

    d = np.asarray(d_m, float)
    p = np.asarray(rss_dbm, float)
    ok = np.isfinite(d) & np.isfinite(p) & (d > 0)
    if ok.sum() < 10:
        raise InputError(f"radio_statistics: expected at least 10 valid pairs, got {int(ok.sum())}")
    d, p = d[ok], p[ok]
    m = PathLossModel().fit(p, d)
    q = np.percentile(p, [5, 50, 95])
    return {"p0_dbm": float(m.p0_dbm_), "alpha": float(m.alpha_), "sigma_db": float(m.sigma_db_),
            "n": int(m.n_), "rss_min_dbm": float(p.min()), "rss_p5_dbm": float(q[0]),
            "rss_median_dbm": float(q[1]), "rss_p95_dbm": float(q[2]), "rss_max_dbm": float(p.max()),
            "d_median_m": float(np.median(d)), "d_max_m": float(d.max())}


def session_radio_pairs(session: Session, device: str = "phone",
                        anchor_ids: list[str] | None = None) -> tuple[FloatArray, FloatArray]:
    """(true distance, RSS) of every measurement of ``device`` in a session with truth.

    ``anchor_ids``: restrict to these anchors (default all).
    """
    if session.truth is None or session.anchors is None or device not in session.wifi:
        raise InputError(f"session {session.name!r}: needs truth, anchors and wifi_{device}")
    w = session.wifi[device]
    keep = np.ones(len(w), bool) if anchor_ids is None else np.isin(w.anchor_id, anchor_ids)
    t = w.t_s[keep]
    k = session.anchors.index_of(w.anchor_id[keep])
    x = np.interp(t, session.truth.t_s, session.truth.x_m)
    y = np.interp(t, session.truth.t_s, session.truth.y_m)
    d = np.hypot(session.anchors.x_m[k] - x, session.anchors.y_m[k] - y)
    return d, w.rss_dbm[keep].astype(float)


def rtt_hku_pairs(root: str | Path, scene: str = "Library") -> tuple[FloatArray, FloatArray]:
    """(true distance, RSS) of the real ``rtt_hku`` scene (``clean_data/dataset_<scene>.csv``)."""
    p = Path(root) / "clean_data" / f"dataset_{scene}.csv"
    if not p.is_file():
        raise InputError("rtt_hku scene file not found", p)
    with p.open(newline="", encoding="utf-8") as fh:
        rows = csv.reader(fh)
        header = [h.strip() for h in next(rows)]
        if "real_dis" not in header or "RSS" not in header:
            raise InputError("expected columns real_dis and RSS", p, 1)
        i_d, i_r = header.index("real_dis"), header.index("RSS")
        d, r = [], []
        for line, row in enumerate(rows, start=2):
            try:
                d.append(float(row[i_d]))
                r.append(float(row[i_r]))
            except (ValueError, IndexError):
                raise InputError("expected numbers in real_dis and RSS", p, line) from None
    return np.array(d), np.array(r)


# --------------------------------------------------------------------------------------- gait


def _resample(imu: ImuLog, gyr: FloatArray) -> tuple[FloatArray, FloatArray]:
    t = imu.t_s
    tu = np.arange(t[0], t[-1], 1.0 / GAIT_RATE_HZ)
    g = np.column_stack([np.interp(tu, t, gyr[:, k]) for k in range(3)])
    return tu, g


def _acc_excess_rms(imu: ImuLog) -> float:
    acc = imu.acc_b_mps2
    return float(np.sqrt(np.mean((np.linalg.norm(acc, axis=1) - GRAVITY_MPS2) ** 2)))


def gait_statistics(imu: ImuLog) -> dict[str, float]:
    """Gait statistics of one walking segment of a pocket IMU log (see the module docstring).

    Parameters
    ----------
    imu : ImuLog
        A walking segment (at least 1.5 s; spectra need ~5 s for a fine resolution) with a
        gyroscope.

    Returns
    -------
    dict
        ``pitch_ptp_deg`` (median thigh swing amplitude), ``cadence_steps_per_s``, ``stride_peak_hz``,
        ``swing_rate_p99_dps``, ``gyro_rms_dps``, ``acc_excess_rms_mps2``,
        ``psd_share_<lo>_<hi>hz`` per band, ``duration_s``.
    """
    if imu.gyr_b_radps is None:
        raise InputError("gait_statistics: the IMU log has no gyroscope")
    if imu.t_s[-1] - imu.t_s[0] < 1.5:
        raise InputError("gait_statistics: expected a walking segment of at least 1.5 s")
    _, g = _resample(imu, imu.gyr_b_radps)
    g0 = g - g.mean(axis=0)
    _, _, vt = np.linalg.svd(g0, full_matrices=False)
    swing = g0 @ vt[0]
    sos = butter(2, [0.3, 6.0], btype="band", fs=GAIT_RATE_HZ, output="sos")
    ang = sosfiltfilt(sos, np.cumsum(swing) / GAIT_RATE_HZ)
    if np.max(ang) < -np.min(ang):  # orient so that the sharp (swing) maxima are positive
        ang = -ang
    peaks, _ = find_peaks(ang, distance=int(0.6 * GAIT_RATE_HZ))
    ptp = [np.ptp(ang[a:b + 1]) for a, b in zip(peaks[:-1], peaks[1:], strict=True)]
    f, pxx = welch(swing, fs=GAIT_RATE_HZ, nperseg=min(len(swing), 512))
    band = (f >= 0.5) & (f <= 1.6)
    f_stride = float(f[band][np.argmax(pxx[band])]) if band.any() else float("nan")
    fn, pn = f, pxx
    tot = float(np.sum(pn[fn <= 15.0]))
    out = {
        "duration_s": float(imu.t_s[-1] - imu.t_s[0]),
        "pitch_ptp_deg": float(np.degrees(np.median(ptp))) if ptp else float("nan"),
        "cadence_steps_per_s": float(2.0 * GAIT_RATE_HZ / np.median(np.diff(peaks)))
        if len(peaks) > 1 else float("nan"),
        "stride_peak_hz": f_stride,
        "swing_rate_p99_dps": float(np.degrees(np.percentile(np.abs(swing), 99))),
        "gyro_rms_dps": float(np.degrees(np.sqrt(np.mean(np.sum(g0 ** 2, axis=1))))),
        "acc_excess_rms_mps2": _acc_excess_rms(imu),
    }
    for lo, hi in BANDS_HZ:
        m = (fn >= lo) & (fn < hi)
        out[f"psd_share_{lo:g}_{hi:g}hz"] = float(np.sum(pn[m]) / tot) if tot > 0 else float("nan")
    return out


def walking_windows(session: Session, window_s: float = 7.0, min_speed_mps: float = 0.8
                    ) -> list[tuple[float, float]]:
    """Straight walking windows of a simulated session (truth speed, no turn), ``(t0, t1)`` s.

    Comparable to the real recordings' walking bouts (:func:`real_gait_segments`, ~5-10 s).
    """
    tr = session.truth
    if tr is None:
        raise InputError(f"session {session.name!r} has no truth")
    v = tr.extra["speed_mps"]
    if tr.heading_rad is None:
        raise InputError(f"session {session.name!r}: truth without heading_rad")
    yaw_rate = np.abs(np.gradient(np.unwrap(tr.heading_rad), tr.t_s))
    ok = (v > min_speed_mps) & (yaw_rate < 0.1)
    out = []
    i, n = 0, len(ok)
    while i < n:
        if not ok[i]:
            i += 1
            continue
        j = i
        while j < n and ok[j]:
            j += 1
        t0, t1 = tr.t_s[i], tr.t_s[j - 1]
        k = 0
        while t0 + (k + 1) * window_s <= t1:
            out.append((float(t0 + k * window_s), float(t0 + (k + 1) * window_s)))
            k += 1
        i = j
    return out


def turn_windows(session: Session, window_s: float = 7.0) -> list[tuple[float, float]]:
    """Windows centred on each interior landmark (a turn) of a simulated session, ``(t0, t1)`` s.

    Comparable to the real bouts, which contain a turn.
    """
    if session.landmarks is None or session.imu is None:
        raise InputError(f"session {session.name!r} has no landmarks / IMU")
    t = session.landmarks.t_s[1:-1]
    lo, hi = session.imu.t_s[0], session.imu.t_s[-1]
    return [(float(c - window_s / 2), float(c + window_s / 2)) for c in t
            if c - window_s / 2 >= lo and c + window_s / 2 <= hi]


def real_gait_segments(root: str | Path, min_s: float = 4.0, mode: str = "bout"
                       ) -> list[tuple[str, str, ImuLog]]:
    """The walking segments of the real ``sp_sw_har`` pocket recordings.

    ``mode="bout"``: one per execution, from the first to the last WALKING sample (walk, ~180 deg
    turn while stepping, walk back; 5-9 s). ``mode="runs"``: every WALKING run alone (straight
    walking, ~2-3 s each; use ``min_s`` ~ 1.5).

    Returns
    -------
    list of (execution_id, placement, ImuLog)
    """
    from pocketnav.readers import _sp_sw_har_files as sp_sw_har

    out = []
    for info in sp_sw_har.discover(root):
        ex = sp_sw_har.load(info)
        walk = [(t0, t1) for label, t0, t1 in ex.segments() if label == "WALKING"]
        if mode == "runs":
            out += [(info.execution_id, info.placement, ex.imu.slice_time(a, b))
                    for a, b in walk if b - a >= min_s]
        elif walk and walk[-1][1] - walk[0][0] >= min_s:
            out.append((info.execution_id, info.placement, ex.imu.slice_time(walk[0][0], walk[-1][1])))
    return out
