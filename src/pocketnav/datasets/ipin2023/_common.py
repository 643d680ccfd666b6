"""The ipin2023 checks' parameters and the helpers shared by the BLE and the PDR checks.

Everything is documented in the package docstring (:mod:`pocketnav.datasets.ipin2023`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.errors import InputError
from pocketnav.imu.handheld import HANDHELD, HandheldConfig
from pocketnav.metrics import error_stats
from pocketnav.records import Anchors, Landmarks
from pocketnav.reference import reference_positions
from pocketnav.session import Session

NAME = "ipin2023"

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Ipin2023Config:
    """Parameters of the ipin2023 checks (all documented in the package docstring).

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
    steps : HandheldConfig
        The hand-held step detector (module docstring; :mod:`pocketnav.imu.handheld`, whose
        defaults it is).
    still_std_mps2, still_window_s : float
        Standing still = moving standard deviation of the norm below this over this window.
    """

    level_height_m: float = 4.0
    window_s: float = 3.0
    min_h_m: float = 1.0
    steps: HandheldConfig = HANDHELD
    still_std_mps2: float = 0.25
    still_window_s: float = 1.0


DEFAULT = Ipin2023Config()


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


def _trial_header(session: Session) -> dict[str, Any]:
    """The trial's description heading its metrics: phone, level, presses, split, sources."""
    t0, tm, t1 = _split_time(session)
    return {
        "phone": session.meta["devices"]["phone"].get("model"),
        "floor": session.meta.get("floor"),
        "n_landmarks": len(_landmarks(session)),
        "reference_s": [t0, t1], "split_at_s": tm,
        "line_counts": session.meta["source"]["line_counts"],
        "imu_rates_hz": {k: session.meta["source"]["clock"].get(k)
                         for k in ("acce_rate_hz", "gyro_rate_hz")},
    }


def _walk_floor(session: Session) -> int:
    fl = session.meta.get("landmarks_floor") or [0]
    return int(np.median(fl))


def _path_length(landmarks: Any, t0: float, t1: float) -> float:
    t = np.union1d(landmarks.t_s[(landmarks.t_s >= t0) & (landmarks.t_s <= t1)], [t0, t1])
    p = reference_positions(landmarks, t)
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T)))


def _stats(e: FloatArray) -> dict[str, Any]:
    return error_stats(e)
