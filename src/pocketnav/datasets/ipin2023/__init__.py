"""``ipin2023``: IPIN 2023 Track 3 GetSensorData logfiles (hand-held phone, BLE beacons, POSI).

Dataset: Torres-Sospedra et al., *Datasets and Supporting Materials for the IPIN 2023 Competition
Track 3 (Smartphone-based, off-site)*, Zenodo, doi:10.5281/zenodo.8362205. Layout::

    ROOT/logfiles/*.txt       GetSensorData logfiles (one trial each; any .txt below ROOT that
                              sniffs as GetSensorData counts)
    ROOT/BLE_Locations.csv    bleID, Lat, Lon, floor of the deployed iBeacons
    ROOT/references.csv       map tie points (pointID, Lat, Lon); point 9999 is the frame origin

Read with :mod:`pocketnav.readers.getsensordata` (see there for clocks, floors, line types) by the
loaders of :mod:`pocketnav.readers._ipin2023_files` (:func:`discover`, :func:`load`,
:func:`site_frame`, re-exported here). The phone is held in front of the chest: the thigh-pitch step
method of :mod:`pocketnav.imu` does not apply, so this check uses a hand-held pedestrian dead
reckoning defined here. Modules: :mod:`.ble` (BLE ranging and WLS), :mod:`.pdr` (hand-held PDR);
this one runs both on every trial (:func:`validate`) and draws the figures.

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

from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.datasets.ipin2023._common import (
    DEFAULT,
    NAME,
    FloatArray,
    Ipin2023Config,
    _floors,
    _landmarks,
    _split_time,
    _stats,
    _walk_floor,
)
from pocketnav.datasets.ipin2023.ble import ble_ranges, check_ble, weighted_centroid
from pocketnav.datasets.ipin2023.pdr import check_pdr, handheld_steps, vertical_rate
from pocketnav.errors import InputError
from pocketnav.readers._ipin2023_files import TrialInfo, discover, load, site_frame
from pocketnav.session import Session

__all__ = ["NAME", "Ipin2023Config", "DEFAULT", "REPORT_COLUMNS", "TrialInfo", "discover",
           "site_frame", "load", "ble_ranges", "weighted_centroid", "check_ble", "handheld_steps",
           "vertical_rate", "check_pdr", "check_trial", "validate", "figures"]

REPORT_COLUMNS = ("phone", "floor", "n_landmarks", "pdr.n_steps", "pdr.along_reference.rmse_m",
                  "pdr.along_reference_return.rmse_m", "pdr.final_error_m",
                  "pdr.heading_change_total_deg", "ble.pathloss.alpha",
                  "ble.ranging_test.median_abs_error_m", "ble.wls_test.rmse_m",
                  "ble.wls_test.p90_m", "ble.wls_test.fix_share")
"""Flattened unit keys shown in the validation report's table (all metrics stay in the JSON)."""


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
