"""The positioning model: everything calibration and tuning learn, in one versioned,
self-describing JSON file, read once per command.

A :class:`PositioningModel` holds

- ``rss``: :class:`pocketnav.rss.models.RssModels`: the path-loss model of each device, optional
  per-anchor path-loss models, and the Gaussian-mixture ranging models of the paper's cases;
- ``step_model``: the walker's :class:`pocketnav.imu.StepModel` when it was fitted (None otherwise);
- ``fusion``: the filters' tuned :class:`pocketnav.fusion.config.FusionConfig` (the defaults when the
  model was not tuned: ``fusion_tuned`` says which);
- metadata: the calibration ``config``, the ``inputs`` (sessions used) and ``fit_stats``.

File format (``save_model`` / ``load_model``), version 2::

    {"format": "pocketnav-model", "format_version": 2, "pocketnav_version": "...",
     "created_utc": "...", "config": {calibration...}, "inputs": [...], "fit_stats": {...},
     "rss": {"epoch_s": 1.0, "window_s": 1.0,
             "pathloss": {device: {params, p0_dbm, alpha, sigma_db, n}},
             "pathloss_per_anchor": {device: {anchor_id: {...}}},
             "gmm": {case: {params, n_rss, weights, means, covariances, bic, converged, n}}},
     "step_model": {...} | null,
     "fusion": {"ekf": {...}, "ekf_hb": {...}, "ekf_tc": {...}} | null}

Version 1 files (pocketnav 0.x before the method table) still load: their tuned filter
configurations sat in ``config["ekf"]`` / ``["ekf_hb"]`` / ``["ekf_tc"]`` (with the paper
filter's gate named ``gate_nis``) and become the ``fusion`` section. Other versions get a clear
error.

GMM parameters are stored explicitly (weights, means, full covariances; JSON floats round-trip
float64 exactly) and restored into :class:`~pocketnav.rss.GmmRanging` (and a ``sklearn``
``GaussianMixture``) that give bit-identical results.
"""

from __future__ import annotations

import datetime as _dt
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pocketnav import __version__
from pocketnav.csvio import atomic_write_text, read_json
from pocketnav.errors import ConfigError, InputError
from pocketnav.fusion.config import CONFIG_KEYS, FusionConfig
from pocketnav.imu import StepModel
from pocketnav.rss.models import GMM_KEYS, RssModels

FORMAT_NAME = "pocketnav-model"
FORMAT_VERSION = 2
READS_VERSIONS = (1, 2)

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "GMM_KEYS", "PositioningModel", "RssModels",
           "load_model", "save_model"]


def created_utc() -> str:
    """The creation time written in a model file: now, or the time given by the environment
    variable ``SOURCE_DATE_EPOCH`` (Unix seconds; the reproducible-builds convention), so that the
    same inputs can give the same bytes."""
    import os

    epoch = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    when = _dt.datetime.now(_dt.UTC)
    if epoch:
        try:
            when = _dt.datetime.fromtimestamp(int(epoch), _dt.UTC)
        except (ValueError, OverflowError, OSError):
            raise InputError(f"SOURCE_DATE_EPOCH: expected Unix seconds, got {epoch!r}") from None
    return when.strftime("%Y-%m-%dT%H:%M:%SZ")


@dataclass
class PositioningModel:
    """Calibrated models for positioning (see module docstring).

    Attributes
    ----------
    rss : RssModels
    step_model : pocketnav.imu.StepModel or None
    config : dict
        The calibration configuration (JSON-ready).
    fusion : FusionConfig
        Every filter's configuration (tuned on the calibration walk when ``fusion_tuned``).
    fusion_tuned : bool
        Whether ``fusion`` was tuned (False: the defaults).
    inputs : list of dict
        The sessions the model was fitted on (name, path, what was used).
    fit_stats : dict
        Fit statistics (counts per case, BIC, feature selection scores, ranging errors...).
    version : str
        pocketnav version that fitted it.
    created_utc : str
        ISO time of the fit.
    """

    rss: RssModels
    step_model: Any = None
    config: dict[str, Any] = field(default_factory=dict)
    fusion: FusionConfig = field(default_factory=FusionConfig)
    fusion_tuned: bool = False
    inputs: list[dict[str, Any]] = field(default_factory=list)
    fit_stats: dict[str, Any] = field(default_factory=dict)
    version: str = __version__
    created_utc: str = field(default_factory=lambda: created_utc())

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT_NAME,
            "format_version": FORMAT_VERSION,
            "pocketnav_version": self.version,
            "created_utc": self.created_utc,
            "config": self.config,
            "inputs": self.inputs,
            "fit_stats": self.fit_stats,
            "rss": self.rss.to_dict(),
            "step_model": None if self.step_model is None else self.step_model.to_dict(),
            "fusion": self.fusion.to_dict() if self.fusion_tuned else None,
        }

    @classmethod
    def from_dict(cls, d: Any, path: str | Path | None = None) -> PositioningModel:
        """Inverse of :meth:`to_dict`; InputError (naming ``path``) on anything malformed."""
        if not isinstance(d, dict):
            raise InputError("expected a JSON object (a pocketnav model file)", path)
        if d.get("format") != FORMAT_NAME:
            raise InputError(f"not a pocketnav model file: format={d.get('format')!r} (expected "
                             f"{FORMAT_NAME!r})", path)
        version = d.get("format_version")
        if version not in READS_VERSIONS:
            raise InputError(f"model format_version {version!r} is not supported "
                             f"(this pocketnav {__version__} reads versions {READS_VERSIONS})", path)
        try:
            rss = RssModels.from_dict(d["rss"])
            step = None
            if d.get("step_model") is not None:
                step = StepModel.from_dict(d["step_model"])
            config = dict(d.get("config", {}))
            block: Any
            if version == 1:  # the tuned filters lived in the calibration config
                block = {k: config.pop(k) for k in CONFIG_KEYS if isinstance(config.get(k), dict)}
            else:
                block = d.get("fusion")
            try:
                fusion = FusionConfig.from_dict(block) if block else FusionConfig()
            except ConfigError as exc:
                raise InputError(f"model file: fusion section: {exc}", path) from None
            return cls(rss=rss, step_model=step, config=config, fusion=fusion,
                       fusion_tuned=bool(block),
                       inputs=list(d.get("inputs", [])), fit_stats=dict(d.get("fit_stats", {})),
                       version=str(d.get("pocketnav_version", "?")),
                       created_utc=str(d.get("created_utc", "")))
        except InputError as exc:
            if exc.path is None and path is not None:
                raise InputError(exc.detail, path) from None
            raise
        except KeyError as exc:
            raise InputError(f"model file: missing key {exc}", path) from None
        except (TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"model file: malformed ({exc})", path) from None


def save_model(model: PositioningModel, path: str | Path) -> Path:
    """Write ``model`` as JSON, atomically. Returns the path."""
    path = Path(path)
    atomic_write_text(path, json.dumps(model.to_dict(), indent=1) + "\n")
    return path


def load_model(path: str | Path) -> PositioningModel:
    """Read a model file written by :func:`save_model` (InputError on bad / other-version files)."""
    path = Path(path)
    return PositioningModel.from_dict(read_json(path, "a model file"), path)


def model_summary(model: PositioningModel, path: str | Path | None = None) -> dict[str, Any]:
    """What ``pocketnav info MODEL`` prints: the model at a glance, from its file alone (the
    sessions it was fitted on, each device's path-loss model, the ranging GMMs, the step model,
    whether the filters were tuned, and the calibration's notes), one JSON-able dict."""
    d = model.to_dict()
    rss = d["rss"]
    return {
        "file": None if path is None else str(path), "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION, "written_by": model.version,
        "created_utc": model.created_utc,
        "inputs": [{k: i.get(k) for k in ("name", "positions", "observations")}
                   for i in model.inputs],
        "pathloss": {dev: {k: p.get(k) for k in ("p0_dbm", "alpha", "sigma_db", "n")}
                     for dev, p in sorted(rss["pathloss"].items())},
        "pathloss_per_anchor": {dev: len(v) for dev, v in sorted(
            rss["pathloss_per_anchor"].items())},
        "gmm": {case: {"components": len(g["weights"]), "n": g.get("n"),
                       "converged": g.get("converged")} for case, g in sorted(rss["gmm"].items())},
        "window_s": rss["window_s"], "epoch_s": rss["epoch_s"],
        "step_model": d["step_model"],
        "fusion_tuned": model.fusion_tuned,
        "notes": list(model.fit_stats.get("notes") or []),
    }


def format_model_summary(s: dict[str, Any]) -> str:
    """:func:`model_summary` as text, one topic a line."""
    ins = "; ".join(f"{i['name']}" + (f" ({i['positions']} positions)" if i.get("positions")
                                       else "") for i in s["inputs"])
    lines = [f"{s['file'] or 'model'}: {s['format']} v{s['format_version']} (written by "
             f"pocketnav {s['written_by']}, {s['created_utc']}), fitted on "
             f"{len(s['inputs'])} session(s)" + (f": {ins}" if ins else "")]
    lines.append("path loss: " + ("; ".join(
        f"{dev} P0 {p['p0_dbm']:.1f} dBm, exponent {p['alpha']:.2f}, sigma {p['sigma_db']:.1f} dB"
        f" ({p['n']} measurements)" for dev, p in s["pathloss"].items()) or "none")
        + "; per anchor: " + (", ".join(f"{dev} {n}" for dev, n in
                                        s["pathloss_per_anchor"].items() if n) or "none"))
    lines.append("ranging GMMs: " + (", ".join(
        f"case {c} {g['components']} component(s) ({g['n']} observations"
        + ("" if g["converged"] is not False else ", not converged") + ")"
        for c, g in s["gmm"].items()) or "none")
        + f"; pairing window {s['window_s']:g} s, epoch {s['epoch_s']:g} s")
    sm = s["step_model"]
    lines.append("steps: " + ("none fitted (the default step model)" if sm is None else
                              f"S = {sm['a_m_per_rad']:.3f} m/rad x thigh-pitch amplitude + "
                              f"{sm['b_m']:.3f} m"))
    lines.append("filters: " + ("tuned on the calibration walk" if s["fusion_tuned"] else
                                "the defaults (not tuned)"))
    lines += [f"note: {n}" for n in s["notes"]]
    return "\n".join(lines)
