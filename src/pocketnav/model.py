"""The positioning model: everything calibration learns, in one versioned, self-describing JSON file.

A :class:`PositioningModel` holds

- ``rss``: :class:`RssModels`: the path-loss model of each device
  (:class:`pocketnav.rss.PathLossModel`), optional per-anchor path-loss models, and the
  Gaussian-mixture ranging models (:class:`pocketnav.rss.GmmRanging`) of the paper's cases
  ``"A"`` (phone + watch), ``"B"`` (phone only, the anchor not heard by the watch), ``"C"`` (watch
  only), plus ``"phone"`` (every phone observation: the phone-only GMM ablation, where no watch
  exists to define case B);
- ``step_model``: the walker's :class:`pocketnav.imu.StepModel` when it was fitted (None
  otherwise; the IMU block is imported lazily so the RSS block works without it);
- metadata: the calibration ``config``, the ``inputs`` (sessions used) and ``fit_stats``.

File format (``save_model`` / ``load_model``)::

    {"format": "pocketnav-model", "format_version": 1, "pocketnav_version": "...",
     "created_utc": "...", "config": {...}, "inputs": [...], "fit_stats": {...},
     "rss": {"epoch_s": 1.0, "window_s": 1.0,
             "pathloss": {device: {params, p0_dbm, alpha, sigma_db, n}},
             "pathloss_per_anchor": {device: {anchor_id: {...}}},
             "gmm": {case: {params, n_rss, weights, means, covariances, bic, converged, n}}},
     "step_model": {...} | null}

GMM parameters are stored explicitly (weights, means, full covariances; JSON floats round-trip
float64 exactly) and restored into :class:`GmmRanging` (and a ``sklearn`` ``GaussianMixture``)
that give bit-identical results.
"""

from __future__ import annotations

import datetime as _dt
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pocketnav import __version__
from pocketnav.csvio import atomic_write_text
from pocketnav.errors import InputError

if TYPE_CHECKING:  # imported lazily at run time: pocketnav.rss imports this module
    from pocketnav.rss.gmm import GmmRanging
    from pocketnav.rss.pathloss import PathLossModel

FORMAT_NAME = "pocketnav-model"
FORMAT_VERSION = 1
GMM_KEYS = ("A", "B", "C", "phone")


@dataclass
class RssModels:
    """Fitted RSS models.

    Attributes
    ----------
    pathloss : dict device -> PathLossModel
    pathloss_per_anchor : dict device -> dict anchor_id -> PathLossModel
        Only anchors with enough calibration data (see :class:`pocketnav.rss.CalibrationConfig`).
    gmm : dict case -> GmmRanging
        Keys among ``"A"``, ``"B"``, ``"C"``, ``"phone"``.
    window_s : float
        Quasi-simultaneous pairing window the GMMs were fitted with, s.
    epoch_s : float
        Epoch length, s.
    """

    pathloss: dict[str, PathLossModel] = field(default_factory=dict)
    pathloss_per_anchor: dict[str, dict[str, PathLossModel]] = field(default_factory=dict)
    gmm: dict[str, GmmRanging] = field(default_factory=dict)
    window_s: float = 1.0
    epoch_s: float = 1.0

    def pathloss_for(self, device: str, anchor_id: str) -> PathLossModel:
        """The anchor's own model if fitted, else the device's."""
        per = self.pathloss_per_anchor.get(device, {})
        if anchor_id in per:
            return per[anchor_id]
        if device not in self.pathloss:
            raise InputError(f"the model has no path-loss model for device {device!r} "
                             f"(has {sorted(self.pathloss)})")
        return self.pathloss[device]

    def to_dict(self) -> dict[str, Any]:
        return {
            "epoch_s": self.epoch_s,
            "window_s": self.window_s,
            "pathloss": {k: v.to_dict() for k, v in self.pathloss.items()},
            "pathloss_per_anchor": {dev: {a: m.to_dict() for a, m in per.items()}
                                    for dev, per in self.pathloss_per_anchor.items()},
            "gmm": {k: v.to_dict() for k, v in self.gmm.items()},
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RssModels:
        from pocketnav.rss.gmm import GmmRanging
        from pocketnav.rss.pathloss import PathLossModel

        try:
            gmm = {}
            for k, v in d["gmm"].items():
                if k not in GMM_KEYS:
                    raise InputError(f"rss.gmm: unknown case {k!r} (expected one of {GMM_KEYS})")
                gmm[k] = GmmRanging.from_dict(v)
            return cls(
                pathloss={k: PathLossModel.from_dict(v) for k, v in d["pathloss"].items()},
                pathloss_per_anchor={dev: {a: PathLossModel.from_dict(m) for a, m in per.items()}
                                     for dev, per in d.get("pathloss_per_anchor", {}).items()},
                gmm=gmm,
                window_s=float(d["window_s"]),
                epoch_s=float(d["epoch_s"]),
            )
        except KeyError as exc:
            raise InputError(f"rss: missing key {exc}") from None
        except (AttributeError, TypeError) as exc:
            raise InputError(f"rss: malformed section ({exc})") from None


@dataclass
class PositioningModel:
    """Calibrated models for positioning (see module docstring).

    Attributes
    ----------
    rss : RssModels
    step_model : pocketnav.imu.StepModel or None
    config : dict
        The calibration configuration (JSON-ready).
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
    inputs: list[dict[str, Any]] = field(default_factory=list)
    fit_stats: dict[str, Any] = field(default_factory=dict)
    version: str = __version__
    created_utc: str = field(
        default_factory=lambda: _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"))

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
        }

    @classmethod
    def from_dict(cls, d: Any, path: str | Path | None = None) -> PositioningModel:
        """Inverse of :meth:`to_dict`; InputError (naming ``path``) on anything malformed."""
        if not isinstance(d, dict):
            raise InputError("expected a JSON object (a pocketnav model file)", path)
        if d.get("format") != FORMAT_NAME:
            raise InputError(f"not a pocketnav model file: format={d.get('format')!r} (expected "
                             f"{FORMAT_NAME!r})", path)
        if d.get("format_version") != FORMAT_VERSION:
            raise InputError(f"model format_version {d.get('format_version')!r} is not supported "
                             f"(this pocketnav {__version__} reads version {FORMAT_VERSION})", path)
        try:
            rss = RssModels.from_dict(d["rss"])
            step = None
            if d.get("step_model") is not None:
                try:
                    from pocketnav.imu import StepModel
                except ImportError:
                    raise InputError("the model has a step_model but pocketnav.imu is not "
                                     "available", path) from None
                step = StepModel.from_dict(d["step_model"])
            return cls(rss=rss, step_model=step, config=dict(d.get("config", {})),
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
    if not path.is_file():
        raise InputError("model file not found", path)
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON ({exc.msg})", path, exc.lineno) from None
    except UnicodeDecodeError:
        raise InputError("not a text (UTF-8) file", path) from None
    return PositioningModel.from_dict(d, path)
