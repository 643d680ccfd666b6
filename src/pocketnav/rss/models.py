"""The fitted RSS models of a positioning model (:class:`RssModels`): the path-loss model of each
receiver, optional per-anchor path-loss models and the Gaussian-mixture ranging models of the
paper's cases. Stored in the model file's ``"rss"`` section (:mod:`pocketnav.model`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from pocketnav.errors import InputError
from pocketnav.rss.gmm import GmmRanging
from pocketnav.rss.pathloss import PathLossModel

GMM_KEYS = ("A", "B", "C", "phone")
"""The GMM cases a model may hold: ``"A"`` (phone + watch), ``"B"`` (phone only, the anchor not
heard by the watch), ``"C"`` (watch only), and ``"phone"`` (every phone observation: the
phone-only GMM ablation, where no watch exists to define case B)."""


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
