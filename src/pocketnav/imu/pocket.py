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
every ``oxford_steps`` walk, and on 83 of 95 ``sp_sw_har`` executions: the others are subject
s06 (labelled back), whose phone lies sideways (``|mat_tb[1, 2]|`` ~ 0.97: screen normal along the
swing axis) or whose screen normal tilts up the thigh in a back pocket, and s10_07 / s10_10
(tilt below 1 deg). The inverted cue is right on all 95. With the gait cue below: 91 of 95 right,
none wrong, four "unknown" (the cues disagree), the same with the threshold chosen
leave-subject-out.

A third cue, from the gait, only ever says "back" (gyroscope logs only):

- **Step harmonic**: ``r = rho(T / 2)``, the walking pitch's autocorrelation half a stride later
  (:class:`~pocketnav.imu.gait.GaitRhythm`). A front-pocket thigh swing is dominated by its
  fundamental (``r`` -0.40 to -0.59 on the 21 ``sp_sw_har`` front executions); a phone on the
  buttock also tilts with the pelvis at every step, which adds the second harmonic and raises
  ``r`` (-0.05 to -0.34 on s06, +0.03 / +0.32 on the ``oxford_steps`` back walks). Many back
  pockets swing like a front one (s04 -0.6), so a low ``r`` says nothing: the cue is one-sided,
  ``r > half_stride_back_min`` means back. Not used without a gyroscope: the accelerometer-only
  pitch carries the walk's linear accelerations, and one ``oxford_steps`` front walk
  (Samsung_Carmelo_Hard_FrontPocket_2) reaches ``r`` = -0.22.

Combination: the geometric label when the geometry can tell and the gait cue does not contradict
it; ``"unknown"`` when the geometry says front and the gait cue says back (the cues disagree:
four s06 executions whose screen normal tilts up the thigh in a back pocket); when the geometry
is silent because the phone lies sideways or is not tilted, the gait cue's "back" (with the
geometric inverted cue), else ``"unknown"``. ``half_stride_back_min`` (:data:`HALF_STRIDE_BACK_MIN`)
is chosen by leave-subject-out on ``sp_sw_har`` (:func:`pocketnav.imu.cv.plateau_leave_group_out`;
``sp_sw_har.validate`` reports each execution with the threshold chosen on the other subjects).

The confidence of a geometric label is ``min(|g| / TILT_FULL, |u|, 1)``; of a gait label
``min((r - half_stride_back_min) / CORR_FULL, |u|, 1)``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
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
HALF_STRIDE_BACK_MIN = -0.37
"""Above this ``rho(T / 2)`` the gait says "back" (leave-subject-out choice on all the shared
``sp_sw_har`` executions: the middle of the best plateau of :data:`HALF_STRIDE_GRID`,
``scripts/imu_pockets.py``)."""
CORR_FULL = 0.1
"""``r - half_stride_back_min`` at which the gait cue counts as fully confident."""
HALF_STRIDE_GRID = tuple(round(-0.6 + 0.01 * k, 2) for k in range(51))
"""Candidate ``half_stride_back_min`` values (-0.60 to -0.10)."""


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
    cue : str
        Which cue named front/back: ``"geometry"``, ``"gait"`` or ``""`` (unknown).
    half_stride_corr : float
        ``rho(T / 2)`` the gait cue read (NaN without one).
    """

    label: str
    confidence: float
    back_score: float
    inverted_score: float
    reason: str = ""
    cue: str = ""
    half_stride_corr: float = float("nan")

    @property
    def is_back(self) -> bool | None:
        return None if self.label == UNKNOWN else self.label.startswith("back")

    def to_dict(self) -> dict[str, Any]:
        def f(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        return {"label": self.label, "confidence": self.confidence, "back_score": f(self.back_score),
                "inverted_score": f(self.inverted_score), "reason": self.reason, "cue": self.cue,
                "half_stride_corr": f(self.half_stride_corr)}


def classify_pocket(placement: Any, rhythm: Any = None,
                    half_stride_back_min: float = HALF_STRIDE_BACK_MIN) -> PocketPlacement:
    """Name the pocket from a :class:`~pocketnav.imu.placement.Placement` (``mat_tb``) and the
    gait rhythm.

    Parameters
    ----------
    placement : Placement
    rhythm : GaitRhythm, optional
        Its ``half_stride_corr`` feeds the gait cue (only when ``placement.source == "gyro"``).
    half_stride_back_min : float
        The gait cue's threshold (see the module docstring).

    Returns
    -------
    PocketPlacement
    """
    geo = _geometric(placement)
    r = float("nan")
    if rhythm is not None and getattr(placement, "source", "gyro") == "gyro":
        r = float(rhythm.half_stride_corr)
    gait_back = bool(np.isfinite(r) and r > half_stride_back_min)
    g, u = geo.back_score, geo.inverted_score
    if geo.label != UNKNOWN:
        if gait_back and not geo.label.startswith("back"):
            return PocketPlacement(UNKNOWN, 0.0, g, u, f"the cues disagree: the screen normal says "
                                   f"front, the gait (rho(T/2) = {r:+.2f}) back", "", r)
        return replace(geo, cue="geometry", half_stride_corr=r)
    silent = geo.reason.startswith(("the phone lies sideways", "the screen normal is not tilted"))
    if gait_back and silent and abs(u) >= MIN_LONG_AXIS:
        conf = float(min((r - half_stride_back_min) / CORR_FULL, abs(u), 1.0))
        return PocketPlacement("back" + ("_inv" if u > 0 else ""), conf, g, u, "", "gait", r)
    return replace(geo, half_stride_corr=r)


def _geometric(placement: Any) -> PocketPlacement:
    """The two geometric cues alone (module docstring)."""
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
