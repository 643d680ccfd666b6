"""Tuning the EKF's Q and R on a calibration walk (never on the evaluation paths).

The paper hand-tuned one fixed Q/R for all paths and methods (values lost). We replace the hand by
a small, documented grid search:

- inputs: one calibration session (the simulator's calibration walk, or a real walk with landmarks)
  and the positioning model calibrated on it;
- the IMU track, the PDR speed/heading and both WLS fix sets are computed once
  (:func:`pocketnav.fusion.methods.prepare_inputs`), then the EKF is re-run for every grid point;
- score = mean over ``ekf-phone`` and ``ekf-smart`` of the RMSE on that walk, against the exact
  truth when the session has it, else against the landmark reference (epochs inside the landmark
  span); the one configuration with the lowest score is used for both methods and every path (the
  paper's "general configuration").

Caveat (stated in ``docs/fusion.md``): the RSS models were fitted on the same walk, so its WLS fixes
are in-sample and slightly better than on new walks; the chosen R_pos is then on the optimistic side.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pocketnav.errors import InputError
from pocketnav.evaluate import reference_positions, truth_positions
from pocketnav.fusion.ekf import EkfConfig
from pocketnav.fusion.methods import FusionInputs, ekf_track, prepare_inputs
from pocketnav.session import Session

DEFAULT_GRID: dict[str, tuple[float, ...]] = {
    "r_xy_m2": (4.0, 9.0, 16.0, 36.0, 64.0, 144.0),
    "q_xy_m2ps": (0.01, 0.05, 0.2, 1.0),
    "r_psi_rad2": (0.0025, 0.01, 0.04, 0.16),
    "q_psi_rad2ps": (0.001, 0.01, 0.05, 0.2),
}
"""The grid searched by default (every other value stays at the base configuration's)."""

HB_GRID: dict[str, tuple[float, ...]] = {
    "r_xy_m2": (16.0, 36.0, 144.0, 576.0),
    "q_xy_m2ps": (0.01, 0.05, 0.2),
    "q_bias_rad2ps": (1e-6, 1e-5, 1e-4, 1e-3),
    "q_psi_rad2ps": (0.2, 12.8),
    "r_psi_rad2": (0.0025, 0.04),
}
"""The grid for the heading-bias variant (``methods=HB_METHODS``)."""

HB_METHODS = ("ekf-phone-hb", "ekf-smart-hb")
"""The heading-bias filters tuned together (one configuration, as for the paper's two EKFs). The
smoothed ``*-rts`` methods are not tuned: they smooth the run of their filter, with its
configuration."""


@dataclass
class TuningResult:
    """The chosen configuration, its score and every grid point's score (``config`` is an
    :class:`EkfConfig`, or a ``TcEkfConfig`` from the tightly-coupled filter's tuning)."""

    config: Any
    score_m: float
    scored_against: str
    table: list[dict[str, Any]]
    at_edge: list[str]

    def to_dict(self) -> dict[str, Any]:
        best = sorted(self.table, key=lambda r: r["score_m"])[:10]
        return {"config": self.config.to_dict(), "score_m": self.score_m,
                "scored_against": self.scored_against, "grid_size": len(self.table),
                "at_grid_edge": self.at_edge, "top10": best}


def score_config(inputs: FusionInputs, ref_xy_m: np.ndarray, inside: np.ndarray, config: EkfConfig,
                 methods: Sequence[str] = ("ekf-phone", "ekf-smart")) -> float:
    """Mean RMSE (m) of the EKF methods against ``ref_xy_m`` over the ``inside`` epochs."""
    rmses = []
    for nm in methods:
        tr, _ = ekf_track(inputs, nm, config)
        d = tr.xy_m[inside] - ref_xy_m[inside]
        rmses.append(float(np.sqrt(np.nanmean(np.sum(d * d, axis=1)))))
    return float(np.mean(rmses))


def tune_on_calibration(
    session: Session, model: Any, base: EkfConfig | None = None,
    grid: Mapping[str, Sequence[float]] | None = None,
    methods: Sequence[str] = ("ekf-phone", "ekf-smart"), inputs: FusionInputs | None = None,
    max_extend: int = 3,
) -> TuningResult:
    """Grid search of the EKF noise values on one calibration session (see module docstring)."""
    base = EkfConfig() if base is None else base
    grid = DEFAULT_GRID if grid is None else grid
    inp = prepare_inputs(session, model, list(methods), strict=True) if inputs is None else inputs
    if session.truth is not None:
        ref = truth_positions(session.truth, inp.t_s)
        against = "truth"
    elif session.landmarks is not None and len(session.landmarks) >= 2:
        ref = reference_positions(session.landmarks, inp.t_s)
        against = "landmark reference"
    else:
        raise InputError("tuning needs a calibration session with truth or landmarks", session.path)
    inside = np.all(np.isfinite(ref), axis=1)
    keys = list(grid)
    table: list[dict[str, Any]] = []
    best: tuple[float, EkfConfig] | None = None
    for values in itertools.product(*(grid[k] for k in keys)):
        cfg = base.replace(**dict(zip(keys, values, strict=True)))
        s = score_config(inp, ref, inside, cfg, methods)
        table.append({**dict(zip(keys, values, strict=True)), "score_m": s})
        if best is None or s < best[0]:
            best = (s, cfg)
    if best is None:
        raise InputError("tune_on_calibration: the grid is empty")
    # a best value on the grid's edge: extend that axis outwards (x4 / /4 per step, up to
    # ``max_extend`` steps) with the other values held at the best point
    bounds = {k: (min(grid[k]), max(grid[k])) for k in keys}
    for _ in range(max_extend):
        moved = False
        for k in keys:
            lo, hi = bounds[k]
            v = getattr(best[1], k)
            if len(grid[k]) < 2 or v not in (lo, hi) or v <= 0:
                continue
            cand = v * 4.0 if v == hi else v / 4.0
            cfg = best[1].replace(**{k: cand})
            sc = score_config(inp, ref, inside, cfg, methods)
            table.append({**{kk: getattr(cfg, kk) for kk in keys}, "score_m": sc, "extended": k})
            bounds[k] = (min(lo, cand), max(hi, cand))
            if sc < best[0]:
                best = (sc, cfg)
                moved = True
        if not moved:
            break
    edge = [k for k in keys if len(grid[k]) > 1 and getattr(best[1], k) in bounds[k]]
    return TuningResult(best[1], best[0], against, table, edge)


def tune_model_ekf(session: Session, model: Any) -> dict[str, Any]:
    """Tune the paper's EKF (``ekf-phone`` + ``ekf-smart``, one shared configuration as in the
    paper), the heading-bias variant and the tightly-coupled filter
    (:func:`pocketnav.fusion.ekf_tc.tune_tc_on_calibration`) on one calibration session, and
    store the configurations in ``model.config["ekf"]`` / ``["ekf_hb"]`` / ``["ekf_tc"]`` (and the
    tuning summaries in ``model.fit_stats["ekf_tuning"]``), so that a model file carries the
    noise values it was tuned with.

    Returns ``{"ekf": TuningResult, "ekf_hb": TuningResult, "ekf_tc": TcTuningResult}``.
    """
    from pocketnav.fusion.ekf_tc import RANGES_OF, TC_METHODS, tune_tc_on_calibration

    inp = prepare_inputs(session, model, ["ekf-phone", "ekf-smart", *TC_METHODS], strict=True)
    res: dict[str, Any] = {
        "ekf": tune_on_calibration(session, model, inputs=inp),
        "ekf_hb": tune_on_calibration(session, model, grid=HB_GRID, inputs=inp,
                                      methods=HB_METHODS),
        "ekf_tc": tune_tc_on_calibration(session, model, inputs=inp,
                                         ranges={m: inp.ranges[w] for m, w in RANGES_OF.items()})}
    for key, r in res.items():
        model.config[key] = r.config.to_dict()
    model.fit_stats["ekf_tuning"] = {k: r.to_dict() for k, r in res.items()}
    return res
