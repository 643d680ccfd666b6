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

Hand-held PDR (acceleration-norm peaks + Weinberg length + the phone's yaw or the gyro heading)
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
    to the second landmark. When the logfile has AHRS lines (the phone's fused orientation), the
    heading is instead the phone's yaw plus an offset fitted on the outbound half's straight
    segments (:func:`pocketnav.imu.handheld.fit_heading_offset`): the gyro-only heading drifted
    79-279 deg over the 38 shared trials; both net turns are reported, with the reference's own
    (``heading_change_reference_deg``). The track starts at the first landmark at its press time. Reported: step count and cadence, error at each
    press, RMSE / p90 along the reference on the 1 s grid, for the return half and overall.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.datasets.ipin2023._common import DEFAULT, NAME, Ipin2023Config, _trial_header
from pocketnav.datasets.ipin2023.ble import ble_ranges, check_ble, plot_ble, weighted_centroid
from pocketnav.datasets.ipin2023.pdr import check_pdr, handheld_steps, plot_pdr, vertical_rate
from pocketnav.errors import InputError
from pocketnav.metrics import error_stats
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
    unit = _trial_header(session)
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
    pooled: list[np.ndarray] = []
    for info in trials:
        try:
            unit, arrays = check_trial(load(info), config)
        except InputError as exc:
            units[info.trial_id] = {"error": str(exc)}
            continue
        units[info.trial_id] = unit
        if "fix_error_m" in arrays["ble"]:
            pooled.append(arrays["ble"]["fix_error_m"])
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
        "ble_wls_pooled": error_stats(np.concatenate(pooled) if pooled else np.zeros(0)),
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
        ax.set_aspect("equal")
        ax.set_xlabel("x east (m)")
        ax.set_ylabel("y north (m)")
        ax.set_title(f"{info.trial_id} (level {s.meta.get('floor')})", fontsize=9)
        plot_pdr(ax, s, arrays["pdr"])
        plot_ble(ax, bx, s, arrays["ble"])
        ax.legend(fontsize=7)
        fig.tight_layout()
        p = out_dir / f"validation_ipin2023_{info.trial_id}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
