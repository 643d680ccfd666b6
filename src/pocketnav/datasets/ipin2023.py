"""``ipin2023``: IPIN 2023 Track 3 GetSensorData logfiles (hand-held phone, BLE beacons, POSI).

Dataset: Torres-Sospedra et al., *Datasets and Supporting Materials for the IPIN 2023 Competition
Track 3 (Smartphone-based, off-site)*, Zenodo, doi:10.5281/zenodo.8362205. Layout::

    ROOT/logfiles/*.txt       GetSensorData logfiles (one trial each; any .txt below ROOT that
                              sniffs as GetSensorData counts)
    ROOT/BLE_Locations.csv    bleID, Lat, Lon, floor of the deployed iBeacons
    ROOT/references.csv       map tie points (pointID, Lat, Lon); point 9999 is the frame origin

Read with :mod:`pocketnav.readers.getsensordata` (see there for clocks, floors, line types). The
phone is held in front of the chest: the thigh-pitch step method of :mod:`pocketnav.imu` does not
apply, so this check uses a hand-held pedestrian dead reckoning defined here.

Reference path
    The POSI presses, constant speed between consecutive presses
    (:func:`pocketnav.reference.reference_positions`). Each training trial walks out along a list of
    landmarks and back along the same list, so the trial is split at its middle press ``m =
    (L - 1) // 2``: the **outbound** half ``[t_0, t_m]`` calibrates, the **return** half
    ``[t_m, t_{L-1}]`` tests (same places, opposite direction, never used for fitting).

BLE ranging
    Log-distance path loss (:class:`pocketnav.rss.PathLossModel`, ``P = P0 - 10 alpha log10 d``)
    fitted on the outbound half's advertisements against the reference distance to the beacon,
    ``d = sqrt(|p_ref(t) - a|^2 + dz^2)``, ``dz = LEVEL_HEIGHT_M * (floor_beacon - floor_walk)``
    (beacons on other levels are heard through the floor). One model for all beacons (the
    advertised "power" field is not to be trusted, says the annex). Reported on the return half:
    ranging error ``d_hat - d`` (median absolute, RMSE) and the error of ``log10 d``.

BLE WLS
    1 s epochs (:mod:`pocketnav.epochs`); per beacon the median RSS of its advertisements in the
    ``window_s`` seconds before the epoch end (BLE advertisements are sparse: ~0.5 per beacon per
    second), inverted to a 3-D range ``d_hat`` (sigma ``sigma_d`` from the model), made horizontal
    ``d_h = sqrt(max(d_hat^2 - dz^2, min_h^2))`` with ``sigma_h = sigma_d * d_hat / d_h``, and solved by
    :func:`pocketnav.rss.wls.wls_csr` (>= 3 beacons). Errors against the reference at the epoch
    ends, for the fits of the return half (model from the outbound half). Baseline without a
    ranging model: the power-weighted centroid of the heard beacons, ``p = sum w_k a_k / sum w_k``,
    ``w_k = 10^(RSS_k / 10)`` (:func:`weighted_centroid`), on the same epochs.

Hand-held PDR (acceleration-norm peaks + Weinberg length + gyro heading)
    ``a(t) = |f_b(t)|`` resampled to a uniform grid and low-passed (zero-phase 2nd-order
    Butterworth, ``step_lowpass_hz``); each peak of ``a - g`` higher than ``min_peak_mps2`` with
    prominence ``min_prominence_mps2`` and at least ``min_step_s`` after the previous one is a step
    (of either foot: a hand-held phone sees every step). Step length (Weinberg, Analog Devices
    AN-602, 2002): ``L_k = K (a_max,k - a_min,k)^(1/4)`` with the extremes of the low-passed norm
    since the previous step; ``K`` is fitted on the outbound half (reference path length / sum of
    ``(a_max - a_min)^(1/4)``). Heading: the gyroscope's component about the vertical,
    ``psi_dot = omega_b . u_b - b``, ``u_b`` = the low-passed specific-force direction (up), bias ``b``
    = the median of ``omega_b . u_b`` while standing still before the first press (the annex's
    trials start with the walker standing), integrated from ``psi_0`` = the direction from the first
    to the second landmark. The AHRS lines (the phone's fused orientation) are *not* used. The track
    starts at the first landmark at its press time. Reported: step count and cadence, error at each
    press, RMSE / p90 along the reference on the 1 s grid, for the return half and overall.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.epochs import epoch_times, n_epochs
from pocketnav.errors import InputError
from pocketnav.frames import GRAVITY_MPS2, wrap_angle
from pocketnav.geo import LocalFrame
from pocketnav.metrics import error_stats
from pocketnav.records import Anchors, Landmarks
from pocketnav.reference import reference_positions
from pocketnav.session import Session

NAME = "ipin2023"

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Ipin2023Config:
    """Parameters of the ipin2023 checks (all documented in the module docstring).

    Attributes
    ----------
    level_height_m : float
        Height of one level number, m: ``dz = level_height_m * floor difference``. The annex gives
        no heights; 4 m per level puts the basement (level -2) 8 m below the ground floor, in
        line with the ~1.06 hPa median PRES difference between the two shared trials (~8.8 m at
        8.3 m/hPa; different phones, recorded 5 h apart, so only a plausibility check).
    window_s : float
        BLE RSS window before each epoch end, s.
    min_h_m : float
        Floor of the horizontal range, m.
    step_lowpass_hz, min_peak_mps2, min_prominence_mps2, min_step_s : float
        Step detector (module docstring).
    resample_hz : float
        Uniform grid for filtering the accelerometer norm, Hz.
    gravity_lowpass_hz : float
        Low-pass of the specific force giving the vertical direction, Hz.
    still_std_mps2, still_window_s : float
        Standing still = moving standard deviation of the norm below this over this window.
    """

    level_height_m: float = 4.0
    window_s: float = 3.0
    min_h_m: float = 1.0
    step_lowpass_hz: float = 3.0
    min_peak_mps2: float = 0.6
    min_prominence_mps2: float = 0.8
    min_step_s: float = 0.33
    resample_hz: float = 50.0
    gravity_lowpass_hz: float = 0.5
    still_std_mps2: float = 0.25
    still_window_s: float = 1.0


DEFAULT = Ipin2023Config()

REPORT_COLUMNS = ("phone", "floor", "n_landmarks", "pdr.n_steps", "pdr.along_reference.rmse_m",
                  "pdr.along_reference_return.rmse_m", "pdr.final_error_m",
                  "pdr.heading_change_total_deg", "ble.pathloss.alpha",
                  "ble.ranging_test.median_abs_error_m", "ble.wls_test.rmse_m",
                  "ble.wls_test.p90_m", "ble.wls_test.fix_share")
"""Flattened unit keys shown in the validation report's table (all metrics stay in the JSON)."""


@dataclass(frozen=True)
class TrialInfo:
    """One logfile: ``trial_id`` is its stem."""

    trial_id: str
    path: Path
    root: Path


def discover(root: str | Path) -> list[TrialInfo]:
    """Every GetSensorData logfile under ``root`` (sorted), with the site files of ``root``."""
    from pocketnav.readers.getsensordata import sniff

    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{NAME}: not a folder", root)
    return [TrialInfo(p.stem, p, root) for p in sorted(root.rglob("*.txt"))
            if p.name != "ZZ_README.txt" and sniff(p)]


def site_frame(root: str | Path) -> LocalFrame:
    """The site's floor frame: ``references.csv`` point 9999 (InputError if the file is missing)."""
    from pocketnav.readers.getsensordata import frame_from_tie_points

    p = Path(root) / "references.csv"
    if not p.is_file():
        raise InputError(f"{NAME}: references.csv (site tie points) not found", p)
    return frame_from_tie_points(p)


def load(info: TrialInfo) -> Session:
    """Read one trial in the site frame with the beacon table."""
    from pocketnav.readers.getsensordata import read_ble_locations, read_getsensordata

    locs_p = info.root / "BLE_Locations.csv"
    locs = read_ble_locations(locs_p) if locs_p.is_file() else None
    frame = site_frame(info.root)
    s = read_getsensordata(info.path, frame, locs)
    s.meta["name"] = info.trial_id
    s.meta["ble_locations_local"] = []
    for b in locs or []:
        x, y = frame.to_local(b["lat_deg"], b["lon_deg"])
        s.meta["ble_locations_local"].append({"ble_id": b["ble_id"], "x_m": float(x),
                                              "y_m": float(y), "floor": b["floor"]})
    return s


# ------------------------------------------------------------------------------------- helpers


def _landmarks(session: Session) -> Landmarks:
    if session.landmarks is None:
        raise InputError(f"{NAME}: trial has no POSI landmarks", session.path)
    return session.landmarks


def _floors(anc: Anchors) -> NDArray[np.int64]:
    return np.zeros(len(anc), np.int64) if anc.floor is None else np.asarray(anc.floor, np.int64)


def _split_time(session: Session) -> tuple[float, float, float]:
    lm = _landmarks(session)
    if len(lm) < 3:
        raise InputError(f"{NAME}: trial needs at least 3 POSI landmarks", session.path)
    m = (len(lm) - 1) // 2
    return float(lm.t_s[0]), float(lm.t_s[m]), float(lm.t_s[-1])


def _walk_floor(session: Session) -> int:
    fl = session.meta.get("landmarks_floor") or [0]
    return int(np.median(fl))


def _path_length(landmarks: Any, t0: float, t1: float) -> float:
    t = np.union1d(landmarks.t_s[(landmarks.t_s >= t0) & (landmarks.t_s <= t1)], [t0, t1])
    p = reference_positions(landmarks, t)
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T)))


def _stats(e: FloatArray) -> dict[str, Any]:
    return error_stats(e)


# ---------------------------------------------------------------------------------- BLE checks


def ble_ranges(session: Session, config: Ipin2023Config = DEFAULT) -> dict[str, FloatArray]:
    """Per BLE advertisement inside the reference interval: time, beacon index, RSS, true distance.

    Returns
    -------
    dict of (R,) arrays
        ``t_s``, ``anchor`` (row in ``session.anchors``), ``rss_dbm``, ``d_m`` (3-D reference
        distance), ``dz_m`` (vertical offset).
    """
    ble, anc = session.wifi.get("ble"), session.anchors
    empty = {k: np.zeros(0) for k in ("t_s", "anchor", "rss_dbm", "d_m", "dz_m")}
    if ble is None or anc is None or not len(ble):
        return empty
    idx = anc.index_of(ble.anchor_id)
    ref = reference_positions(_landmarks(session), ble.t_s)
    ok = (idx >= 0) & np.all(np.isfinite(ref), axis=1)
    if not ok.any():
        return empty
    i = idx[ok]
    dz = config.level_height_m * (_floors(anc)[i] - _walk_floor(session))
    dxy = ref[ok] - anc.xy_m[i]
    d = np.sqrt(np.sum(dxy * dxy, axis=1) + dz * dz)
    return {"t_s": ble.t_s[ok], "anchor": i.astype(float), "rss_dbm": ble.rss_dbm[ok], "d_m": d,
            "dz_m": dz.astype(float)}


def _identity_check(session: Session, rg: dict[str, FloatArray], k: int,
                    config: Ipin2023Config) -> dict[str, Any]:
    """Does the beacon's RSS fall with the distance to its documented location?

    Pearson correlation of RSS with ``log10 d`` (negative when the location is right) for the
    documented location and for every location of the beacon table; the best (most negative)
    location is reported, and ``ambiguous`` when the runner-up is within 0.1 of it.
    """
    m = rg["anchor"] == k
    if m.sum() < 10:
        return {"corr_rss_log10d": None}
    ref = reference_positions(_landmarks(session), rg["t_s"][m])
    wf = _walk_floor(session)
    corr = {}
    for b in session.meta.get("ble_locations_local", []):
        dz = config.level_height_m * (b["floor"] - wf)
        d = np.sqrt((ref[:, 0] - b["x_m"]) ** 2 + (ref[:, 1] - b["y_m"]) ** 2 + dz * dz)
        if np.ptp(d) > 0 and np.ptp(rg["rss_dbm"][m]) > 0:
            corr[b["ble_id"]] = float(np.corrcoef(np.log10(d), rg["rss_dbm"][m])[0, 1])
    own = float(np.corrcoef(np.log10(rg["d_m"][m]), rg["rss_dbm"][m])[0, 1]) \
        if np.ptp(rg["d_m"][m]) > 0 and np.ptp(rg["rss_dbm"][m]) > 0 else None
    out: dict[str, Any] = {"corr_rss_log10d": own}
    if corr:
        ranked = sorted(corr, key=corr.get)  # type: ignore[arg-type]
        out["best_location"] = ranked[0]
        out["best_corr"] = corr[ranked[0]]
        out["ambiguous"] = bool(len(ranked) > 1 and corr[ranked[1]] - corr[ranked[0]] < 0.1)
    return out


def _epoch_ranges(session: Session, model: Any, t_ep: FloatArray, config: Ipin2023Config):
    """CSR ranges per epoch from the median RSS per beacon in the window before each epoch end."""
    ble, anc = session.wifi["ble"], session.anchors
    if anc is None:
        raise InputError(f"{NAME}: no beacon table", session.path)
    idx = anc.index_of(ble.anchor_id)
    keep = idx >= 0
    t, a, r = ble.t_s[keep], idx[keep], ble.rss_dbm[keep]
    dz_all = config.level_height_m * (_floors(anc) - _walk_floor(session))
    offsets, anchor, axy, dh, sh, rss_med = [0], [], [], [], [], []
    lo = np.searchsorted(t, t_ep - config.window_s, side="left")
    hi = np.searchsorted(t, t_ep, side="right")
    for e in range(len(t_ep)):
        aa, rr = a[lo[e]:hi[e]], r[lo[e]:hi[e]]
        for k in np.unique(aa):
            rss = float(np.median(rr[aa == k]))
            rss_med.append(rss)
            d, s = model.distance(np.array([rss]))
            d3, s3 = float(d[0]), float(s[0])
            dzk = float(dz_all[k])
            h = max(np.sqrt(max(d3 * d3 - dzk * dzk, 0.0)), config.min_h_m)
            anchor.append(int(k))
            axy.append(anc.xy_m[k])
            dh.append(h)
            sh.append(max(s3 * d3 / h, 1e-3))
        offsets.append(len(anchor))
    return (np.array(offsets), np.array(anchor, dtype=np.int64), np.array(axy).reshape(-1, 2),
            np.array(dh), np.array(sh), np.array(rss_med))


def weighted_centroid(offsets: NDArray[np.int64], anchor_xy_m: FloatArray,
                      rss_dbm: FloatArray) -> FloatArray:
    """Baseline fix per epoch: beacon positions weighted by received power ``10^(RSS/10)`` (mW).

    Needs no ranging model, so it separates "the ranges are wrong" from "the beacons cannot place
    the walker". NaN rows for epochs without a beacon.
    """
    out = np.full((len(offsets) - 1, 2), np.nan)
    for e in range(len(offsets) - 1):
        a, b = offsets[e], offsets[e + 1]
        if b > a:
            w = 10.0 ** (rss_dbm[a:b] / 10.0)
            out[e] = (w[:, None] * anchor_xy_m[a:b]).sum(axis=0) / w.sum()
    return out


def check_ble(session: Session, config: Ipin2023Config = DEFAULT) -> tuple[dict[str, Any], dict]:
    """Path-loss ranging (fit outbound, test return) and WLS fixes against the reference.

    Returns
    -------
    metrics : dict
        JSON-ready (see module docstring).
    arrays : dict
        ``ranges`` (from :func:`ble_ranges`), ``model``, ``t_ep``, ``fix_xy_m``, ``ref_xy_m`` (for
        figures).
    """
    from pocketnav.rss import PathLossModel

    t0, tm, t1 = _split_time(session)
    rg = ble_ranges(session, config)
    anc = session.anchors
    out: dict[str, Any] = {
        "n_beacons_known": 0 if anc is None else len(anc),
        "n_advertisements": int(len(rg["t_s"])),
        "beacons_heard": {},
    }
    arrays: dict[str, Any] = {"ranges": rg}
    if anc is not None:
        for k, aid in enumerate(anc.anchor_id.tolist()):
            m = rg["anchor"] == k
            out["beacons_heard"][session.meta["ble_beacons"][aid]["ble_id"] or aid] = {
                "mac": aid, "floor": int(_floors(anc)[k]), "n": int(m.sum()),
                "median_rss_dbm": float(np.median(rg["rss_dbm"][m])) if m.any() else None,
                **_identity_check(session, rg, k, config)}
    fit = rg["t_s"] <= tm
    test = ~fit
    if fit.sum() < 10 or len(np.unique(rg["d_m"][fit])) < 3:
        out["status"] = "too few BLE advertisements with a known beacon in the outbound half"
        return out, arrays
    model = PathLossModel().fit(rg["d_m"][fit], rg["rss_dbm"][fit])
    arrays["model"] = model
    out["pathloss"] = {"p0_dbm": float(model.p0_dbm_), "alpha": float(model.alpha_),
                       "sigma_db": float(model.sigma_db_), "n_fit": int(fit.sum())}
    corr = np.corrcoef(np.log10(rg["d_m"]), rg["rss_dbm"])[0, 1] if len(rg["d_m"]) > 2 else np.nan
    out["corr_rss_log10d"] = float(corr)
    if test.any():
        d_hat, _ = model.distance(rg["rss_dbm"][test])
        e = d_hat - rg["d_m"][test]
        el = np.log10(d_hat) - np.log10(rg["d_m"][test])
        out["ranging_test"] = {"n": int(test.sum()),
                               "median_abs_error_m": float(np.median(np.abs(e))),
                               "rmse_m": float(np.sqrt(np.mean(e * e))),
                               "bias_m": float(np.mean(e)),
                               "rmse_log10_d": float(np.sqrt(np.mean(el * el)))}
    # WLS on the 1 s grid of the return half
    from pocketnav.rss.wls import wls_csr

    t_start = session.t_start_s
    t_ep = epoch_times(t_start, n_epochs(t_start, session.t_end_s))
    t_ep = t_ep[(t_ep > tm) & (t_ep <= t1)]
    arrays["t_ep"] = t_ep
    if len(t_ep) == 0:
        out["wls_test"] = {"n_epochs": 0}
        return out, arrays
    off, anchor, axy, dh, sh, rss_med = _epoch_ranges(session, model, t_ep, config)
    res = wls_csr(off, anchor, axy, dh, sh)
    ref = reference_positions(_landmarks(session), t_ep)
    err = np.hypot(*(res.xy_m - ref).T)
    arrays.update(fix_xy_m=res.xy_m, ref_xy_m=ref)
    cen = weighted_centroid(off, axy, rss_med)
    e_cen = np.hypot(*(cen - ref).T)
    out["centroid_test"] = {
        "all_epochs_with_a_beacon": _stats(e_cen),
        "epochs_with_wls_fix": _stats(np.where(np.isfinite(err), e_cen, np.nan)),
    }
    have = np.isfinite(err)
    st = _stats(err)
    st.update({"n_epochs_total": int(len(t_ep)), "n_epochs_with_fix": int(have.sum()),
               "fix_share": float(have.mean()),
               "n_degenerate": int(np.sum(res.degenerate & have)),
               "median_beacons_per_epoch": float(np.median(res.n_anchors)),
               "max_beacons_per_epoch": int(res.n_anchors.max())})
    if not have.any():
        st["reason"] = (f"at most {int(res.n_anchors.max())} beacons heard per epoch "
                        "(3 needed)")
    out["wls_test"] = st
    return out, arrays


# ----------------------------------------------------------------------------- hand-held PDR


def _butter_lowpass(x: FloatArray, fs_hz: float, fc_hz: float) -> FloatArray:
    from scipy.signal import butter, filtfilt

    b, a = butter(2, fc_hz / (0.5 * fs_hz))
    pad = min(3 * max(len(a), len(b)), len(x) - 1)
    return filtfilt(b, a, x, axis=0, padlen=pad)


def handheld_steps(imu: Any, config: Ipin2023Config = DEFAULT) -> dict[str, FloatArray]:
    """Steps of a hand-held phone from acceleration-norm peaks (module docstring).

    Returns
    -------
    dict
        ``t_s`` (S,) step times, ``weinberg`` (S,) ``(a_max - a_min)^(1/4)`` (m^(1/4) s^(-1/2)),
        ``grid_t_s`` / ``norm_lp_mps2`` (the filtered norm, for figures).
    """
    from scipy.signal import find_peaks

    fs = config.resample_hz
    tg = np.arange(imu.t_s[0], imu.t_s[-1], 1.0 / fs)
    norm = np.interp(tg, imu.t_s, np.linalg.norm(imu.acc_b_mps2, axis=1))
    lp = _butter_lowpass(norm, fs, config.step_lowpass_hz) if len(tg) > 12 else norm
    pk, _ = find_peaks(lp - GRAVITY_MPS2, height=config.min_peak_mps2,
                       prominence=config.min_prominence_mps2,
                       distance=max(int(round(config.min_step_s * fs)), 1))
    w = np.empty(len(pk))
    for j, p in enumerate(pk):
        lo = pk[j - 1] if j else max(p - int(fs), 0)
        w[j] = max(lp[p] - lp[lo:p + 1].min(), 0.0) ** 0.25
    return {"t_s": tg[pk], "weinberg": w, "grid_t_s": tg, "norm_lp_mps2": lp}


def vertical_rate(imu: Any, config: Ipin2023Config = DEFAULT) -> FloatArray:
    """Turn rate about the vertical, ``omega_b . u_b`` (rad/s, counter-clockwise from above)."""
    fs = config.resample_hz
    tg = np.arange(imu.t_s[0], imu.t_s[-1], 1.0 / fs)
    acc = np.column_stack([np.interp(tg, imu.t_s, imu.acc_b_mps2[:, k]) for k in range(3)])
    g = _butter_lowpass(acc, fs, config.gravity_lowpass_hz) if len(tg) > 12 else acc
    g_at = np.column_stack([np.interp(imu.t_s, tg, g[:, k]) for k in range(3)])
    u = g_at / np.linalg.norm(g_at, axis=1, keepdims=True)
    return np.sum(imu.gyr_b_radps * u, axis=1)


def _still_mask(imu: Any, config: Ipin2023Config) -> NDArray[np.bool_]:
    norm = np.linalg.norm(imu.acc_b_mps2, axis=1)
    dt = float(np.median(np.diff(imu.t_s)))
    n = max(int(round(config.still_window_s / dt)), 2)
    k = np.ones(n) / n
    m1 = np.convolve(norm, k, mode="same")
    m2 = np.convolve(norm * norm, k, mode="same")
    return np.sqrt(np.maximum(m2 - m1 * m1, 0.0)) < config.still_std_mps2


def check_pdr(session: Session, config: Ipin2023Config = DEFAULT) -> tuple[dict[str, Any], dict]:
    """Hand-held PDR between the landmarks (K fitted on the outbound half); errors at the presses
    and along the reference."""
    imu, lm = session.imu, _landmarks(session)
    if imu is None or imu.gyr_b_radps is None:
        return {"status": "no accelerometer + gyroscope"}, {}
    t0, tm, t1 = _split_time(session)
    stp = handheld_steps(imu, config)
    ts, w = stp["t_s"], stp["weinberg"]
    inside = (ts > t0) & (ts <= t1)
    ts, w = ts[inside], w[inside]
    out: dict[str, Any] = {"step_detector": "acceleration-norm peaks, Weinberg length",
                           "heading": "gyroscope about the low-passed gravity direction "
                                      "(AHRS lines not used)"}
    cal = ts <= tm
    if cal.sum() < 5:
        out["status"] = "fewer than 5 steps in the outbound half"
        return out, {}
    len_cal_m = _path_length(lm, t0, tm)
    k_weinberg = len_cal_m / float(np.sum(w[cal]))
    step_len = k_weinberg * w
    # heading
    rate = vertical_rate(imu, config)
    still = _still_mask(imu, config) & (imu.t_s < t0)
    bias = float(np.median(rate[still])) if still.sum() >= 25 else 0.0
    psi_dot = rate - bias
    psi_int = np.concatenate([[0.0], np.cumsum(0.5 * (psi_dot[1:] + psi_dot[:-1])
                                               * np.diff(imu.t_s))])
    psi0 = float(np.arctan2(lm.y_m[1] - lm.y_m[0], lm.x_m[1] - lm.x_m[0]))
    psi_at = lambda t: psi0 + np.interp(t, imu.t_s, psi_int) - np.interp(t0, imu.t_s, psi_int)  # noqa: E731
    psi_steps = psi_at(ts)
    xy: FloatArray = np.vstack([np.array([[lm.x_m[0], lm.y_m[0]]]),
                    np.column_stack([lm.x_m[0] + np.cumsum(step_len * np.cos(psi_steps)),
                                     lm.y_m[0] + np.cumsum(step_len * np.sin(psi_steps))])])
    t_track = np.concatenate([[t0], ts])

    def pos(t: FloatArray) -> FloatArray:
        return np.column_stack([np.interp(t, t_track, xy[:, 0]), np.interp(t, t_track, xy[:, 1])])

    e_lm = np.hypot(*(pos(lm.t_s) - np.column_stack([lm.x_m, lm.y_m])).T)
    t_grid = epoch_times(t0, n_epochs(t0, t1))
    t_grid = t_grid[t_grid <= t1]
    ref = reference_positions(lm, t_grid)
    e_grid = np.hypot(*(pos(t_grid) - ref).T)
    ret = t_grid > tm
    len_all_m = _path_length(lm, t0, t1)
    walked = float(np.sum(step_len))
    out.update({
        "n_steps": int(len(ts)), "n_steps_outbound": int(cal.sum()),
        "cadence_steps_per_s": float(len(ts) / (t1 - t0)),
        "weinberg_k": float(k_weinberg),
        "gyro_bias_vertical_radps": bias, "n_still_samples_for_bias": int(still.sum()),
        "reference_length_m": len_all_m, "pdr_length_m": walked,
        "length_error_return_pct": float(100.0 * (float(np.sum(step_len[~cal]))
                                                  / _path_length(lm, tm, t1) - 1.0))
        if _path_length(lm, tm, t1) > 0 else None,
        "error_at_landmarks_m": [float(v) for v in e_lm],
        "final_error_m": float(e_lm[-1]),
        "final_error_pct_of_length": float(100.0 * e_lm[-1] / len_all_m) if len_all_m else None,
        "along_reference": _stats(e_grid),
        "along_reference_return": _stats(e_grid[ret]),
        "heading_change_total_deg": float(np.degrees(psi_at(t1) - psi0)),
        "heading_at_end_vs_reverse_deg": float(np.degrees(wrap_angle(
            psi_at(t1) - np.arctan2(lm.y_m[-1] - lm.y_m[-2], lm.x_m[-1] - lm.x_m[-2])))),
    })
    return out, {"t_track": t_track, "xy_track": xy, "t_grid": t_grid, "e_grid": e_grid,
                 "steps": stp}


# ------------------------------------------------------------------------------------- validate


def check_trial(session: Session, config: Ipin2023Config = DEFAULT) -> tuple[dict[str, Any], dict]:
    """Metrics of one trial (JSON-ready) and the arrays behind them."""
    t0, tm, t1 = _split_time(session)
    unit: dict[str, Any] = {
        "phone": session.meta["devices"]["phone"].get("model"),
        "floor": session.meta.get("floor"),
        "n_landmarks": len(_landmarks(session)),
        "reference_s": [t0, t1], "split_at_s": tm,
        "line_counts": session.meta["source"]["line_counts"],
        "imu_rates_hz": {k: session.meta["source"]["clock"].get(k)
                         for k in ("acce_rate_hz", "gyro_rate_hz")},
    }
    ble, a_ble = check_ble(session, config)
    pdr, a_pdr = check_pdr(session, config)
    unit["ble"] = ble
    unit["pdr"] = pdr
    return unit, {"ble": a_ble, "pdr": a_pdr}


def validate(root: str | Path, config: Ipin2023Config | None = None) -> dict[str, Any]:
    """Run :func:`check_trial` on every logfile under ``root``.

    Returns
    -------
    dict
        ``{"dataset": "ipin2023", "units": {trial_id: {...}}, "summary": {...}, "config": {...}}``.
        Summary: per-trial PDR RMSE along the reference (all and return half), final error, BLE
        ranging and WLS RMSE / p90 on the return half (None where a trial has no fix), and the
        pooled WLS errors.
    """
    config = DEFAULT if config is None else config
    trials = discover(root)
    if not trials:
        raise InputError(f"{NAME}: no GetSensorData logfile (*.txt) under {root}")
    units: dict[str, dict[str, Any]] = {}
    pooled: list[FloatArray] = []
    for info in trials:
        try:
            unit, arrays = check_trial(load(info), config)
        except InputError as exc:
            units[info.trial_id] = {"error": str(exc)}
            continue
        units[info.trial_id] = unit
        b = arrays["ble"]
        if "fix_xy_m" in b:
            pooled.append(np.hypot(*(b["fix_xy_m"] - b["ref_xy_m"]).T))
    ok = {k: u for k, u in units.items() if "error" not in u}
    summary: dict[str, Any] = {
        "n_trials": len(units), "n_errors": len(units) - len(ok),
        "pdr_rmse_m": {k: u["pdr"].get("along_reference", {}).get("rmse_m") for k, u in ok.items()},
        "pdr_rmse_return_m": {k: u["pdr"].get("along_reference_return", {}).get("rmse_m")
                              for k, u in ok.items()},
        "pdr_final_error_m": {k: u["pdr"].get("final_error_m") for k, u in ok.items()},
        "ble_ranging_median_abs_error_m": {k: u["ble"].get("ranging_test", {}).get(
            "median_abs_error_m") for k, u in ok.items()},
        "ble_wls_rmse_m": {k: u["ble"].get("wls_test", {}).get("rmse_m") for k, u in ok.items()},
        "ble_wls_p90_m": {k: u["ble"].get("wls_test", {}).get("p90_m") for k, u in ok.items()},
        "ble_wls_fix_share": {k: u["ble"].get("wls_test", {}).get("fix_share")
                              for k, u in ok.items()},
        "ble_wls_pooled": _stats(np.concatenate(pooled)) if pooled else _stats(np.zeros(0)),
    }
    rmse = [v for v in summary["pdr_rmse_m"].values() if v is not None]
    summary["pdr_rmse_m_worst"] = max(rmse) if rmse else None
    summary["ble_wls_rmse_m_all_trials"] = summary["ble_wls_pooled"]["rmse_m"]
    summary["ble_wls_epochs_with_fix"] = sum(u["ble"].get("wls_test", {}).get(
        "n_epochs_with_fix", 0) for u in ok.values())
    summary["ble_wls_epochs_total"] = sum(u["ble"].get("wls_test", {}).get("n_epochs_total", 0)
                                          for u in ok.values())
    return {"dataset": NAME, "units": units, "summary": summary, "config": asdict(config)}


def figures(result: dict[str, Any], out_dir: str | Path, root: str | Path | None = None,
            config: Ipin2023Config | None = None) -> list[Path]:
    """Map (reference, beacons, WLS fixes, PDR track) and RSS-vs-distance per trial, as PNGs.

    ``root`` is the dataset folder (default: ``result["root"]``); the tracks are recomputed (the
    result holds only metrics). Returns the written paths.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    config = DEFAULT if config is None else config
    root = Path(root if root is not None else result["root"])
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for info in discover(root):
        if info.trial_id not in result["units"] or "error" in result["units"][info.trial_id]:
            continue
        s = load(info)
        _, arrays = check_trial(s, config)
        fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5))
        lm = _landmarks(s)
        ax.plot(lm.x_m, lm.y_m, "k.-", lw=1, label="POSI reference")
        pdr = arrays["pdr"]
        if "xy_track" in pdr:
            ax.plot(pdr["xy_track"][:, 0], pdr["xy_track"][:, 1], "-", color="tab:blue", lw=1,
                    label="hand-held PDR")
        b = arrays["ble"]
        if "fix_xy_m" in b and np.isfinite(b["fix_xy_m"]).any():
            ax.plot(b["fix_xy_m"][:, 0], b["fix_xy_m"][:, 1], ".", color="tab:red", ms=4,
                    label="BLE WLS (return half)")
        if s.anchors is not None:
            fl = _walk_floor(s)
            afl = _floors(s.anchors)
            for k in range(len(s.anchors)):
                same = afl[k] == fl
                ax.plot(s.anchors.x_m[k], s.anchors.y_m[k], "^", ms=9,
                        color="tab:green" if same else "tab:olive", mfc="none" if not same else None)
                ax.annotate(f"{s.meta['ble_beacons'][s.anchors.anchor_id[k]]['ble_id']} "
                            f"(L{afl[k]})", (s.anchors.x_m[k], s.anchors.y_m[k]),
                            fontsize=7)
        ax.set_aspect("equal")
        ax.set_xlabel("x east (m)")
        ax.set_ylabel("y north (m)")
        ax.set_title(f"{info.trial_id} (level {s.meta.get('floor')})", fontsize=9)
        ax.legend(fontsize=7)
        rg = b.get("ranges")
        if rg is not None and len(rg["t_s"]):
            bx.semilogx(rg["d_m"], rg["rss_dbm"], ".", ms=3, alpha=0.5)
            if "model" in b:
                dd = np.geomspace(max(rg["d_m"].min(), 1.0), rg["d_m"].max(), 50)
                m = b["model"]
                bx.semilogx(dd, m.predict_rss(dd), "k-",
                            label=f"fit outbound: P0={m.p0_dbm_:.1f} dBm, "
                                  f"alpha={m.alpha_:.2f}, sigma={m.sigma_db_:.1f} dB")
                bx.legend(fontsize=7)
        bx.set_xlabel("reference distance to beacon (m, 3-D)")
        bx.set_ylabel("BLE RSS (dBm)")
        bx.set_title("BLE RSS vs distance", fontsize=9)
        fig.tight_layout()
        p = out_dir / f"validation_ipin2023_{info.trial_id}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
