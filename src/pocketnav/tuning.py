"""Tuning every filter's noise values on a calibration walk (never on the evaluation paths).

The paper hand-tuned one fixed Q/R for all paths and methods (values lost). pocketnav replaces the
hand by one documented grid search (:func:`grid_search`) run for each configuration of
:class:`~pocketnav.fusion.config.FusionConfig` (:func:`tune_fusion`):

- inputs: one calibration session (the simulator's calibration walk, or a real walk with landmarks)
  and the positioning model calibrated on it; the IMU track, the PDR speed/heading, the WLS fixes
  and the ranges are computed once (:func:`pocketnav.fusion.methods.prepare_inputs`), then the
  filters are re-run for every grid point;
- the methods tuned together are the ``tuned`` methods of the method table sharing a
  ``config_key`` (the paper's ``ekf-phone`` + ``ekf-smart``; the two heading-bias filters; the
  three tightly-coupled filters): one configuration for them all, the paper's "general
  configuration";
- score = mean over those methods of the RMSE on the walk (:func:`pocketnav.metrics.rmse`) against
  the exact truth when the session has it, else against the landmark reference
  (:func:`pocketnav.reference.best_positions`, epochs inside the landmark span); the lowest wins;
- an axis whose best value is on the grid's outer edge is extended outwards with the other values
  held at the best point, up to ``max_extend`` steps: by a fixed factor (``factor``; the
  loosely-coupled grids, x4 / /4) or geometrically by the ratio of its two outermost values
  (``factor=None``; the tightly-coupled grid); a lower edge of 0 ("off") is not extended, and an
  axis still on its edge is reported in ``at_edge``.

Caveat (stated in ``docs/fusion.md``): the RSS models were fitted on the same walk, so its WLS fixes
are in-sample and slightly better than on new walks; the chosen R_pos is then on the optimistic side.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pocketnav.errors import ConfigError, InputError
from pocketnav.fusion.config import CONFIG_KEYS, FusionConfig
from pocketnav.fusion.methods import FusionInputs, filter_track, method_names, prepare_inputs
from pocketnav.metrics import rmse
from pocketnav.reference import best_positions, positions_source
from pocketnav.session import Session

DEFAULT_GRID: dict[str, tuple[float, ...]] = {
    "r_xy_m2": (4.0, 9.0, 16.0, 36.0, 64.0, 144.0),
    "q_xy_m2ps": (0.01, 0.05, 0.2, 1.0),
    "r_psi_rad2": (0.0025, 0.01, 0.04, 0.16),
    "q_psi_rad2ps": (0.001, 0.01, 0.05, 0.2),
}
"""The paper's EKF's grid (every other value stays at the base configuration's)."""

HB_GRID: dict[str, tuple[float, ...]] = {
    "r_xy_m2": (16.0, 36.0, 144.0, 576.0),
    "q_xy_m2ps": (0.01, 0.05, 0.2),
    "q_bias_rad2ps": (1e-6, 1e-5, 1e-4, 1e-3),
    "q_psi_rad2ps": (0.2, 12.8),
    "r_psi_rad2": (0.0025, 0.04),
}
"""The heading-bias variant's grid."""

TC_GRID: dict[str, tuple[Any, ...]] = {
    "range_k": (1.0, 2.0, 4.0),
    "range_r0_m2": (0.0, 4.0),
    "gate_chi2": (0.0, 3.84, 6.63, 10.83),
    "q_xy_m2ps": (0.003, 0.01, 0.05),
    "q_bias_rad2ps": (1e-6, 1e-5, 1e-4),
}
"""The tightly-coupled filter's grid. The robust options ``huber_c`` and ``order`` are not
searched: over five seeds' calibration walks they changed the best score by less than 0.01 m
(``docs/fusion_tc.md``), and leaving them out makes the search 6x shorter (216 points)."""

GRIDS: dict[str, tuple[Mapping[str, Sequence[Any]], float | None]] = {
    "ekf": (DEFAULT_GRID, 4.0), "ekf_hb": (HB_GRID, 4.0), "ekf_tc": (TC_GRID, None)}
"""Per :class:`FusionConfig` key: the grid and the edge-extension factor (None: geometric)."""


@dataclass
class TuningResult:
    """The chosen configuration, its score and every grid point's score (with each tuned
    method's RMSE)."""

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


def grid_search(score: Callable[[Any], tuple[float, dict[str, float]]], base: Any,
                grid: Mapping[str, Sequence[Any]], factor: float | None = 4.0,
                max_extend: int = 3, scored_against: str = "") -> TuningResult:
    """The one grid search (see the module docstring): ``score(config) -> (score_m, details)``
    for every point of ``grid`` (configurations ``base.replace(**point)``), then the edge
    extension. Deterministic: ties keep the first point in grid order."""
    keys = list(grid)
    table: list[dict[str, Any]] = []
    best: tuple[float, Any] | None = None
    for values in itertools.product(*(grid[k] for k in keys)):
        point = dict(zip(keys, values, strict=True))
        cfg = base.replace(**point)
        sc, details = score(cfg)
        table.append({**point, "score_m": sc, **details})
        if best is None or sc < best[0]:
            best = (sc, cfg)
    if best is None:
        raise ConfigError("grid_search: the grid is empty")
    bounds = {k: sorted(grid[k]) for k in keys
              if len(grid[k]) > 1 and not isinstance(grid[k][0], str)}
    for _ in range(max_extend):
        moved = False
        for k, vals in bounds.items():
            v = getattr(best[1], k)
            if v == vals[-1] and (vals[-2] > 0 if factor is None else v > 0):
                cand = v * v / vals[-2] if factor is None else v * factor
            elif v == vals[0] and v > 0:
                cand = v * v / vals[1] if factor is None else v / factor
            else:
                continue
            cfg = best[1].replace(**{k: cand})
            sc, details = score(cfg)
            table.append({**{kk: getattr(cfg, kk) for kk in keys}, "score_m": sc, "extended": k,
                          **details})
            bounds[k] = sorted([*vals, cand])
            if sc < best[0]:
                best = (sc, cfg)
                moved = True
        if not moved:
            break
    edge = [k for k, vals in bounds.items() if getattr(best[1], k) in (vals[0], vals[-1])
            and not (getattr(best[1], k) == 0 == vals[0])]
    return TuningResult(best[1], best[0], scored_against, table, edge)


def edge_advice(key: str, at_edge: Sequence[str], config: Mapping[str, Any],
                max_extend: int = 3) -> list[str]:
    """What to tell the user about the search of configuration ``key`` (a :data:`GRIDS` key) that
    chose ``config``: one line per value widened beyond its grid (the search did widen it) and,
    for each value still on the edge after ``max_extend`` widenings (``at_edge``), what it means
    and what to do."""
    grid = GRIDS.get(key, ({}, None))[0]
    out = []
    for k, vals in grid.items():
        v = config.get(k)
        if not isinstance(v, float | int) or isinstance(v, bool) or isinstance(vals[0], str):
            continue
        lo, hi = min(vals), max(vals)
        span = f"grid {lo:g} .. {hi:g}"
        if k in at_edge:
            side, more = ("upper", "larger") if v >= hi else ("lower", "smaller")
            what = (" (a measurement noise this large: the filter all but ignores that measurement)"
                    if k.startswith("r_") and side == "upper" else "")
            out.append(f"tuning {key}: {k} = {v:g} is still on the {side} edge of its search after "
                       f"{max_extend} widenings ({span}): the calibration walk kept preferring "
                       f"{more} values{what}.")
        elif v > hi or v < lo:
            out.append(f"tuning {key}: {k} widened beyond its grid ({span}) to {v:g}, where the "
                       "search found its best score inside the widened range.")
    edge = [k for k in grid if k in at_edge]
    if edge:
        out.append(f"tuning {key}: what to do about {', '.join(edge)} on an edge: calibrate on a "
                   "longer walk with more turns and landmarks, or set the value(s) yourself in a "
                   "JSON file given to pocketnav track / evaluate --ekf-config (docs/fusion.md).")
    return out


def tuned_methods(key: str) -> tuple[str, ...]:
    """The methods tuned together for the configuration ``key`` (method table, ``tuned=True``)."""
    return method_names(tuned=True, config_key=key)


def tune_filter(session: Session, model: Any, key: str, inputs: FusionInputs | None = None,
                grid: Mapping[str, Sequence[Any]] | None = None, base: Any = None,
                methods: Sequence[str] | None = None, max_extend: int = 3,
                reference: tuple[np.ndarray, str] | None = None) -> TuningResult:
    """Tune the configuration ``key`` of :class:`FusionConfig` (``"ekf"``, ``"ekf_hb"``,
    ``"ekf_tc"``) on one calibration session: :func:`grid_search` over ``grid`` (default
    :data:`GRIDS`) scored on ``methods`` (default :func:`tuned_methods`) against ``reference``
    (``best_positions`` on the inputs' epochs, computed when absent)."""
    if key not in CONFIG_KEYS:
        raise ConfigError(f"tune_filter: unknown configuration {key!r} (expected {CONFIG_KEYS})")
    names = tuple(methods) if methods is not None else tuned_methods(key)
    default_grid, factor = GRIDS[key]
    inp = prepare_inputs(session, model, names, strict=True) if inputs is None else inputs
    ref, against = best_positions(session, inp.t_s, "tuning") if reference is None else reference
    inside = np.all(np.isfinite(ref), axis=1)

    def score(cfg: Any) -> tuple[float, dict[str, float]]:
        r = {f"rmse_{m}": rmse(filter_track(inp, m, cfg)[0].xy_m[inside] - ref[inside])
             for m in names}
        return float(np.mean(list(r.values()))), r

    base = FusionConfig().of(key) if base is None else base
    return grid_search(score, base, default_grid if grid is None else grid, factor, max_extend,
                       against)


def tune_fusion(session: Session, model: Any,
                keys: Sequence[str] = CONFIG_KEYS) -> tuple[FusionConfig, dict[str, TuningResult]]:
    """Tune every filter's configuration on one calibration session (:func:`tune_filter` per key,
    the inputs prepared once). Returns the :class:`FusionConfig` (defaults for keys not tuned) and
    the tuning result of each key."""
    inp, ref = tuning_inputs(session, model, keys)
    res = {k: tune_filter(session, model, k, inputs=inp, reference=ref) for k in keys}
    return fusion_of(res), res


def tuning_inputs(session: Session, model: Any, keys: Sequence[str] = CONFIG_KEYS
                  ) -> tuple[FusionInputs, tuple[np.ndarray, str]]:
    """What every :func:`tune_filter` of :func:`tune_fusion` shares: the inputs of the tuned
    methods of ``keys`` and the one reference (so the keys can also be tuned apart, as the batch
    does, with the same result)."""
    names = [m for k in keys for m in tuned_methods(k)]
    if positions_source(session) is None:  # before the inputs' work
        raise InputError("tuning needs a calibration session with truth or landmarks", session.path)
    inp = prepare_inputs(session, model, names, strict=True)
    return inp, best_positions(session, inp.t_s, "tuning")  # one reference for every filter


def fusion_of(res: Mapping[str, TuningResult]) -> FusionConfig:
    """The :class:`FusionConfig` of the tuning results (defaults for the keys not tuned)."""
    return FusionConfig().replace(**{k: r.config for k, r in res.items()})
