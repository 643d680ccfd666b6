"""The step-length model's fit from walks of known length, and its file format.

The model itself, ``S = a * delta_theta + b``, and its default are
:class:`pocketnav.imu.config.StepModel`; :func:`pocketnav.imu.steps.cycles_to_steps` applies it.

Fit (:func:`fit_step_model`, :func:`fit_step_model_report`)
-----------------------------------------------------------
For every segment ``j`` between consecutive landmark presses of a walk of known geometry, the walked
length ``L_j`` (straight line between the two landmarks, or the true path length when the session
has truth) equals ``a * A_j + b * N_j`` with ``A_j`` the sum of ``delta_theta`` and ``N_j`` the number
of steps in the segment. ``(a, b)`` minimise ``sum_j ((L_j - a A_j - b N_j) / sigma_j)^2`` plus a weak
Gaussian prior centred on :attr:`StepModel.DEFAULT` (std ``PRIOR_STD_A_M_PER_RAD``,
``PRIOR_STD_B_M``) that only matters when the walks cannot separate ``a`` from ``b`` (a single speed);
``sigma_j = FIT_SIGMA_M + FIT_SIGMA_REL * L_j`` (a boundary step split between two segments, a
landmark press late by a step).

File (:func:`step_model_document`, :func:`load_step_model`)
-----------------------------------------------------------
``pocketnav calibrate-steps`` writes the JSON document of :func:`step_model_document` (format
``STEP_MODEL_FORMAT``, version ``STEP_MODEL_VERSION``: the model, the default, the configuration,
the inputs and the fit report); :func:`load_step_model` reads the model back from it (or from any
JSON object with a ``step_model`` entry, or the plain ``{"a_m_per_rad", "b_m"}`` mapping).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pocketnav.errors import InputError
from pocketnav.imu.config import ImuConfig, StepModel
from pocketnav.imu.pdr import ImuResult, run_imu, start_pose_of

PRIOR_STD_A_M_PER_RAD = 0.4
"""Prior std of ``a`` around the default in :func:`fit_step_model`, m/rad."""
PRIOR_STD_B_M = 0.2
"""Prior std of ``b`` around the default in :func:`fit_step_model`, m."""
FIT_SIGMA_M = 0.3
"""Per-segment length uncertainty in :func:`fit_step_model`, m (half a step at each end)."""
FIT_SIGMA_REL = 0.01
"""Relative per-segment length uncertainty in :func:`fit_step_model` (path not straight)."""


def _segment_rows(session: Any, res: ImuResult) -> list[dict[str, Any]]:
    """Per landmark segment: known length, sum of delta_theta, number of steps."""
    lm = session.landmarks
    rows = []
    truth = session.truth
    for k in range(len(lm) - 1):
        t0, t1 = float(lm.t_s[k]), float(lm.t_s[k + 1])
        if truth is not None and len(truth) > 1:
            m = (truth.t_s >= t0) & (truth.t_s <= t1)
            xy = truth.xy_m[m]
            length = float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0
            src = "truth"
        else:
            length = float(math.hypot(lm.x_m[k + 1] - lm.x_m[k], lm.y_m[k + 1] - lm.y_m[k]))
            src = "landmarks"
        sel = (res.steps.t_s > t0) & (res.steps.t_s <= t1)
        d = res.steps.delta_pitch_rad
        rows.append({"t0_s": t0, "t1_s": t1, "length_m": length, "length_source": src,
                     "sum_delta_pitch_rad": float(np.sum(d[sel])) if d is not None else 0.0,
                     "n_steps": int(sel.sum())})
    return rows


def fit_step_model_report(
    sessions: list[Any], config: ImuConfig = ImuConfig(), prior: StepModel = StepModel.DEFAULT
) -> tuple[StepModel, dict[str, Any]]:
    """:func:`fit_step_model` plus a JSON-ready report (segments, residuals, inputs).

    Returns
    -------
    model : StepModel
    report : dict
        ``{"n_sessions", "n_segments", "segments": [...], "rms_residual_m",
        "total_length_m", "total_fitted_m", "prior": {...}}``.
    """
    if not sessions:
        raise InputError("fit_step_model: no sessions given")
    rows: list[dict[str, Any]] = []
    for s in sessions:
        if s.imu is None:
            raise InputError("fit_step_model: session has no IMU log", getattr(s, "path", None))
        if s.landmarks is None or len(s.landmarks) < 2:
            raise InputError("fit_step_model: session needs at least two landmark presses",
                             getattr(s, "path", None))
        res = run_imu(s.imu, start_pose_of(s), StepModel.DEFAULT, config)
        for r in _segment_rows(s, res):
            r["session"] = s.name
            rows.append(r)
    rows = [r for r in rows if r["n_steps"] > 0 and r["length_m"] > 0]
    if not rows:
        raise InputError("fit_step_model: no landmark segment contains detected steps")
    A = np.array([[r["sum_delta_pitch_rad"], r["n_steps"]] for r in rows], dtype=float)
    L = np.array([r["length_m"] for r in rows])
    sig = FIT_SIGMA_M + FIT_SIGMA_REL * L
    M = np.vstack([A / sig[:, None], np.diag([1.0 / PRIOR_STD_A_M_PER_RAD, 1.0 / PRIOR_STD_B_M])])
    z = np.concatenate([L / sig, [prior.a_m_per_rad / PRIOR_STD_A_M_PER_RAD, prior.b_m / PRIOR_STD_B_M]])
    sol, *_ = np.linalg.lstsq(M, z, rcond=None)
    model = StepModel(float(sol[0]), float(sol[1]))
    fitted = A @ sol
    for r, f in zip(rows, fitted, strict=True):
        r["fitted_m"] = float(f)
        r["residual_m"] = float(r["length_m"] - f)
    report = {
        "n_sessions": len(sessions), "n_segments": len(rows), "segments": rows,
        "rms_residual_m": float(np.sqrt(np.mean((L - fitted) ** 2))),
        "total_length_m": float(L.sum()), "total_fitted_m": float(fitted.sum()),
        "prior": {"mean": prior.to_dict(), "std_a_m_per_rad": PRIOR_STD_A_M_PER_RAD,
                  "std_b_m": PRIOR_STD_B_M, "sigma_m": FIT_SIGMA_M, "sigma_rel": FIT_SIGMA_REL},
    }
    return model, report


def fit_step_model(sessions: list[Any], config: ImuConfig = ImuConfig()) -> StepModel:
    """Fit ``(a, b)`` of ``S = a delta_theta + b`` from walks of known length (see module docstring).

    Parameters
    ----------
    sessions : list of Session
        Each with an IMU log and at least two landmark presses (truth, when present, gives the
        exact segment lengths).

    Returns
    -------
    StepModel
    """
    return fit_step_model_report(sessions, config)[0]


STEP_MODEL_FORMAT = "pocketnav-step-model"
STEP_MODEL_VERSION = 1


def step_model_document(model: StepModel, report: dict[str, Any], inputs: list[str],
                        config: ImuConfig = ImuConfig()) -> dict[str, Any]:
    """The self-describing JSON document ``pocketnav calibrate-steps`` writes."""
    from pocketnav import __version__

    return {"format": STEP_MODEL_FORMAT, "format_version": STEP_MODEL_VERSION,
            "created_by": f"pocketnav {__version__}", "step_model": model.to_dict(),
            "model_equation": "S = a_m_per_rad * delta_pitch_rad + b_m (one step of one foot)",
            "default": StepModel.DEFAULT.to_dict(), "config": config.to_dict(), "inputs": inputs,
            "fit": report}


def load_step_model(path: Any) -> StepModel:
    """Read a step model from a ``calibrate-steps`` file (or any JSON with ``step_model``).

    Raises
    ------
    InputError
        Missing / unreadable file, not JSON, or no valid ``step_model``.
    """
    import json
    from pathlib import Path

    from pocketnav.errors import ConfigError

    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"cannot read step model: {exc.strerror}", p) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"not JSON ({exc.msg})", p, exc.lineno) from None
    try:
        return StepModel.from_dict(doc)
    except ConfigError as exc:
        raise InputError(str(exc), p) from None
