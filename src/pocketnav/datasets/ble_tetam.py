"""``ble_tetam``: 12 fixed BLE receivers tracking a moving beacon with AR-annotated ground truth.

Dataset: github.com/philotuxo/Position-Annotated-BLE-RSSI-Dataset (CC0 1.0). Layout used::

    ROOT/cnf/tetam.dev     "Dongles:{mac: [[x, y, z], color, alias], ...}"  (receivers, m)
                           "Beacons:{mac: [[], color, alias]}"
    ROOT/trk/*.mbd         ts_s, sensorMAC, beaconMAC, RSSI_dBm, x, y, z, R(3x3)   (no header)

The geometry is reversed with respect to the paper (fixed receivers, moving transmitter), which
is the same ranging problem: each receiver is an "anchor" and the beacon's RSSI at that receiver
is one measurement (device ``"phone"`` in the session, so the phone-only methods apply). Ranges
are horizontal (the beacon stays at about 1.8 m, the receivers at 1.22 m or 2.30 m: the height
difference is absorbed by the fitted path-loss model). Receivers report ~2 Hz each; several
reports of one receiver in one 1 s epoch are merged by :mod:`pocketnav.rss.pairing`.

Loader repairs (counted in ``Session.repairs``): rows are sorted by time; rows with an RSSI outside
[-130, 0] dBm (two rows of ``straight_05`` report +42 and +29) are dropped
(``rssi_out_of_range_rows_dropped``).

The raw-file loaders (:func:`discover`, :func:`load` and the ``*Info`` records) are
:mod:`pocketnav.readers._ble_tetam_files`, re-exported here.

:func:`validate`: leave-one-track-out: the path-loss model and the GMM are calibrated on the
other tracks and tested on this track: WLS fixes (``wls-phone`` = path loss, ``wls-phone-gmm``)
RMSE / p90 against the ground truth per track, and the ranging errors.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pocketnav.readers._ble_tetam_files import NAME, TrackInfo, discover, load, read_devices

__all__ = ["NAME", "TrackInfo", "read_devices", "discover", "load", "validate", "figures"]


def validate(root: str | Path, config: Any = None) -> dict[str, Any]:
    """Leave-one-track-out WLS and ranging checks (module docstring).

    Returns
    -------
    dict
        ``{"dataset", "units": {track_id: metrics}, "summary": {...}}``.
    """
    import dataclasses

    from pocketnav.calibration import CalibrationConfig
    from pocketnav.datasets.ranging import (
        cross_validate,
        feature_by_groups,
        load_isolated,
        pooled_summary,
    )

    tracks = discover(root)
    if len(tracks) < 2:  # like rtt_hku's single-circle scenes: reported, not an error
        return {"dataset": NAME, "units": {},
                "summary": {"tracks": len(tracks),
                            "note": "only one track: leave-one-track-out needs two, nothing tested"}}
    sessions, failed = load_isolated(tracks, "track_id", load)
    groups = {k: k for k in sessions}
    if len(sessions) < 2:
        return {"dataset": NAME, "units": failed,
                "summary": {"tracks": len(tracks), "n_errors": len(failed),
                            "note": "fewer than two readable tracks: nothing tested"}}
    base = config or CalibrationConfig(fit_step_model=False)
    feature, scores = feature_by_groups(sessions, groups, base)
    metrics, errors = cross_validate(sessions, groups, dataclasses.replace(base, feature=feature))
    pooled = pooled_summary(errors)
    return {"dataset": NAME, "units": {**metrics, **failed},
            "summary": {"tracks": len(tracks), "n_errors": len(failed), "feature": feature,
                        "feature_scores": scores,
                        "pooled": pooled,
                        "protocol": "leave-one-track-out calibration; 1 s epochs; horizontal ranges"}}


def figures(result: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """Per-track ranging and WLS errors of a :func:`validate` result (one PNG)."""
    from pocketnav.datasets.ranging import unit_figure

    if not result["units"]:
        return []
    return [unit_figure(result, Path(out_dir) / "ble_tetam_units.png",
                        "ble_tetam, leave-one-track-out: held-out tracks")]
