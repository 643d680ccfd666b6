"""Which pocket the phone is in: front, back, front inverted, back inverted, or unknown.

:func:`classify_pocket` names the pocket from the body -> thigh rotation ``mat_tb`` that
:func:`pocketnav.imu.placement.estimate_placement` found (rows ``x_t`` forward, ``y_t`` the swing
axis, ``z_t`` down the thigh, in phone-body coordinates), with two geometric cues:

- **Inverted**: ``u = mat_tb[2, 1]``, the phone's long axis ``+y_b`` (towards the top edge)
  projected down the thigh. A phone upright in the pocket has its top towards the hip
  (``u < 0``), an inverted one towards the knee (``u > 0``).
- **Front or back**: ``g = mat_tb[2, 2]``, the screen normal ``+z_b`` projected down the thigh.
  A phone lies flat against the body; the front of the thigh faces forward and slightly up
  (the thigh tapers towards the knee), the buttock backward and down (it curves under), so the
  screen normal of a phone facing out tilts up the thigh in a front pocket (``g < 0``) and down
  it in a back pocket (``g > 0``). It does not depend on the forward/backward sign of the
  thigh frame, which the gait cue gets wrong in back pockets (docs/imu.md). A phone whose
  screen faces the body turns the cue round (nothing tells), and a phone lying sideways (screen
  normal along the swing axis, ``sqrt(mat_tb[0,2]^2 + g^2) < MIN_SAGITTAL``) has no tilt to read.

Measured on the real recordings (``scripts/imu_pockets.py``, docs/imu.md): front / back right on
every ``oxford_steps`` walk, and on 85 of 95 ``sp_sw_har`` executions: the ten others are subject
s06 (labelled back), whose phone lies sideways (``|mat_tb[1, 2]|`` ~ 0.97: screen normal along the
swing axis); they are "unknown" or wrong. The inverted cue is right on all 95.

The label is ``"unknown"`` when ``|g| < MIN_TILT``, ``|u| < MIN_LONG_AXIS`` or the phone lies
sideways. The confidence is ``min(|g| / TILT_FULL, |u|, 1)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

POCKETS = ("front", "back", "front_inv", "back_inv")
"""The pocket placements (names as ``sp_sw_har``'s ``executions_info.csv``), plus ``"unknown"``."""
UNKNOWN = "unknown"

MIN_TILT = 0.02
"""Below this ``|g|`` (about 1 deg of tilt of the screen normal) the front/back cue is silent."""
TILT_FULL = 0.1
"""``|g|`` at which the front/back cue counts as fully confident (about 6 deg of tilt)."""
MIN_LONG_AXIS = 0.3
"""Below this ``|u|`` the phone's long axis is across the thigh and 'inverted' is undefined."""
MIN_SAGITTAL = 0.25
"""Below this the screen normal lies along the swing axis (the phone sits sideways)."""


@dataclass(frozen=True)
class PocketPlacement:
    """The detected pocket.

    Attributes
    ----------
    label : str
        One of :data:`POCKETS` or ``"unknown"``.
    confidence : float
        In [0, 1] (see the module docstring).
    back_score : float
        ``g``: > 0 back, < 0 front.
    inverted_score : float
        ``u``: > 0 inverted.
    reason : str
        Why the label is ``"unknown"`` (empty otherwise).
    """

    label: str
    confidence: float
    back_score: float
    inverted_score: float
    reason: str = ""

    @property
    def is_back(self) -> bool | None:
        return None if self.label == UNKNOWN else self.label.startswith("back")

    def to_dict(self) -> dict[str, Any]:
        return {"label": self.label, "confidence": self.confidence, "back_score": self.back_score,
                "inverted_score": self.inverted_score, "reason": self.reason}


def classify_pocket(placement: Any, rhythm: Any = None) -> PocketPlacement:
    """Name the pocket from a :class:`~pocketnav.imu.placement.Placement` (``mat_tb``).

    Parameters
    ----------
    placement : Placement
    rhythm : GaitRhythm, optional
        Not used by the geometric cues (kept so that a gait cue can join them).

    Returns
    -------
    PocketPlacement
    """
    m = np.asarray(placement.mat_tb, dtype=float)
    g = float(m[2, 2])
    u = float(m[2, 1])
    sagittal = float(np.hypot(m[0, 2], m[2, 2]))
    conf = float(min(abs(g) / TILT_FULL, abs(u), 1.0))
    reason = ""
    if sagittal < MIN_SAGITTAL:
        reason = f"the phone lies sideways (screen normal {sagittal:.2f} in the sagittal plane)"
    elif abs(g) < MIN_TILT:
        reason = f"the screen normal is not tilted along the thigh (|g| = {abs(g):.3f})"
    elif abs(u) < MIN_LONG_AXIS:
        reason = f"the phone's long axis is across the thigh (|u| = {abs(u):.2f})"
    if reason:
        return PocketPlacement(UNKNOWN, conf, g, u, reason)
    label = ("back" if g > 0 else "front") + ("_inv" if u > 0 else "")
    return PocketPlacement(label, conf, g, u)
