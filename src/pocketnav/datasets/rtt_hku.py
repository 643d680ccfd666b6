"""``rtt_hku``: WiFi RSS (and RTT) walks with known access points and continuous ground truth.

Dataset (github.com/haiyaoyu/RTT-Indoor-localization-data-set, MIT), its file layout and what
is read: :mod:`pocketnav.readers._rtt_hku_files`, whose raw-file loaders (:func:`discover`,
:func:`load` and the ``*Info`` records) are re-exported here.

:func:`validate`: per scene, the GMM's distance feature is chosen by leave-one-circle-out
cross-validation of the predictive density (scores reported), then, leave-one-circle-out again,
the RSS models are calibrated on the walks of the other circles *by the same phone* (M1 or M2:
the two phones differ by several dB, and the paper fits one model per device) and tested on this
circle's walk of that phone: ranging error of the log-distance inversion
vs the phone-only GMM on the same observations, and WLS fixes (``wls-phone`` with path loss,
``wls-phone-gmm``) against the ground truth (1 s epochs). See ``docs/rss.md``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pocketnav.errors import InputError
from pocketnav.readers._rtt_hku_files import NAME, UNUSED_XY, WalkInfo, discover, load, read_aps

__all__ = ["NAME", "UNUSED_XY", "WalkInfo", "read_aps", "discover", "load", "validate", "figures"]


def validate(root: str | Path, config: Any = None, only: list[str] | None = None) -> dict[str, Any]:
    """Leave-one-circle-out ranging and WLS checks per scene (module docstring).

    Parameters
    ----------
    root : path
    config : CalibrationConfig, optional
    only : list of str, optional
        Only these scenes (default: every scene discovered).

    Returns
    -------
    dict
        ``{"dataset", "units": {walk_id: metrics}, "summary": {"scenes": {scene: {...}}, ...}}``.
    """
    import dataclasses

    from pocketnav.calibration import CalibrationConfig
    from pocketnav.datasets.ranging import (
        cross_validate,
        feature_by_groups,
        load_isolated,
        pooled_summary,
    )

    base = config or CalibrationConfig(fit_step_model=False)

    root = Path(root)
    walks = discover(root)
    if not walks:
        raise InputError(f"{NAME}: no cleaned walk files found", root)
    units: dict[str, Any] = {}
    scenes: dict[str, Any] = {}
    for scene in sorted({w.scene for w in walks}):
        if only is not None and scene not in only:
            continue
        ws = [w for w in walks if w.scene == scene]
        sessions, failed = load_isolated(ws, "walk_id", load)
        units.update(failed)
        ws = [w for w in ws if w.walk_id in sessions]
        groups = {w.walk_id: w.circle for w in ws}
        if len(set(groups.values())) < 2:
            scenes[scene] = {"note": "only one circle: nothing to test on", "walks": len(ws)}
            continue
        feature, scores = feature_by_groups(sessions, groups, base)
        cfg = dataclasses.replace(base, feature=feature)
        metrics, errors = cross_validate(sessions, groups, cfg,
                                         device_of={w.walk_id: w.device for w in ws})
        units.update(metrics)
        pooled = pooled_summary(errors)
        scenes[scene] = {
            "feature": feature,
            "feature_scores": scores,
            "circles": sorted(set(groups.values()), key=lambda c: (len(c), c)),
            "walks": len(ws),
            "pooled": pooled,
            "gmm_beats_pathloss_ranging": bool(pooled["gmm"]["rmse_m"] < pooled["pathloss"]["rmse_m"]),
        }
    clean = sorted(p.name for p in (root / "clean_data").glob("dataset_*.csv")) \
        if (root / "clean_data").is_dir() else []
    return {"dataset": NAME, "units": units,
            "summary": {"scenes": scenes, "walks": len(walks), "clean_data_files": clean,
                        "n_errors": sum("error" in u for u in units.values()),
                        "protocol": "per scene and phone, leave-one-circle-out calibration; 1 s epochs"}}


def figures(result: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """Per-walk ranging and WLS errors of a :func:`validate` result (one PNG)."""
    from pocketnav.datasets.ranging import unit_figure

    return [unit_figure(result, Path(out_dir) / "rtt_hku_units.png",
                        "rtt_hku, leave-one-circle-out per phone: held-out walks")]
