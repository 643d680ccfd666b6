"""What a report says beyond the tables: which method is the best causal one (shown next to the
paper's five everywhere), whether the report is the paper's replica (only then are the paper's
published values printed), and the findings a reader must not miss (a filter that ignores the
radio, a tuning that ended on the edge of its search).

Every finding is computed from the run's results; the thresholds are named constants here.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from pocketnav.fusion.methods import TABLE, method_spec
from pocketnav.tuning import edge_advice

RADIO_IGNORED_NIS_PER_DOF = 0.15
"""A filter whose radio innovations have a mean NIS/dof below this (1 when its R matches the
actual errors) weighs the radio at least ~6x less than its errors warrant: its track is close to
the PDR's, and the report says so. The replica's filters are at 0.12-0.37 (the heading-bias
filter, which the report does not single out, is the one below); a user's building whose tuned
``r_xy_m2 = 2304`` m2 gave 0.11 (issue 16)."""


@lru_cache(maxsize=1)
def replica_sha256() -> str:
    """sha256 of the packaged replica scenario file (what simulated sessions record)."""
    from pocketnav.sim import REPLICA

    return hashlib.sha256(REPLICA.read_bytes()).hexdigest()


def is_paper_replica(scenario_sha256: str | None) -> bool:
    """Whether a run is the paper's experiment: its scenario is the packaged replica, byte for byte
    (an edited copy, another building or a real recording is not)."""
    return bool(scenario_sha256) and scenario_sha256 == replica_sha256()


def _stats(path_result: Mapping[str, Any], method: str) -> Mapping[str, Any]:
    return (path_result.get("methods", {}).get(method)
            or path_result.get("beyond_paper", {}).get("methods", {}).get(method) or {})


def smoothed_counterpart(method: str) -> str | None:
    """The table's offline counterpart of a causal method: the same spec with ``rts`` (Kalman
    filters) or ``smooth`` (the particle filter) as its smoother; None when the table has none."""
    spec = method_spec(method)
    same = ("source", "receivers", "ranging", "filter")
    for smoother in ("rts", "smooth"):
        for name, other in TABLE.items():
            if other.smoother == smoother and all(getattr(other, f) == getattr(spec, f)
                                                  for f in same):
                return name
    return None


def best_causal(paths: Mapping[str, Mapping[str, Any]]) -> dict[str, Any] | None:
    """The causal (not smoothed) method beyond the paper's five with the lowest mean RMSE over the
    paths against the landmark reference, and its smoothed counterpart when the method table has
    one (the same spec with the filter's own offline smoother: ``rts`` for a Kalman filter,
    ``smooth`` for the particle filter) and it was evaluated on every path. None when no such
    method was evaluated."""
    scores: dict[str, float] = {}
    for name, spec in TABLE.items():
        if spec.paper or spec.smoother != "none":
            continue
        vals = [_stats(r, name).get("rmse_m") for r in paths.values()]
        if vals and all(isinstance(v, float | int) and np.isfinite(v) for v in vals):
            scores[name] = float(np.mean(np.asarray(vals, dtype=float)))
    if not scores:
        return None
    best = min(scores, key=lambda k: scores[k])  # ties: the first in table order
    smoothed = smoothed_counterpart(best)
    ok = smoothed is not None and all(_stats(r, smoothed) for r in paths.values())
    return {"method": best, "smoothed": smoothed if ok else None,
            "mean_rmse_m": scores[best],
            "chosen_by": "lowest mean RMSE over the paths against the landmark reference, among "
                         "the causal methods beyond the paper's five"}


def shown_methods(results: Mapping[str, Any], paper_methods: Sequence[str]) -> list[str]:
    """The methods of every table and figure: the paper's five, then the best causal method and
    its smoothed track (when the results name them)."""
    b = results.get("best_causal") or {}
    extra = [m for m in (b.get("method"), b.get("smoothed")) if m]
    return [*paper_methods, *[m for m in extra if m not in paper_methods]]


def radio_ignored(results: Mapping[str, Any], methods: Sequence[str]) -> list[str]:
    """One sentence per filter among ``methods`` whose mean NIS/dof is below
    :data:`RADIO_IGNORED_NIS_PER_DOF` on every path."""
    out = []
    cfg = results.get("config") or {}
    for m in methods:
        spec = TABLE.get(m)
        if spec is None or spec.filter == "none" or spec.smoother != "none":
            continue
        got = {p: (_stats(r, m).get("nis") or {}).get("mean_per_dof")
               for p, r in results.get("paths", {}).items()}
        vals = {p: float(v) for p, v in got.items() if isinstance(v, float | int)}
        if not vals or len(vals) != len(got):
            continue
        if max(vals.values()) >= RADIO_IGNORED_NIS_PER_DOF:
            continue
        per = ", ".join(f"{v:.2f} ({p})" for p, v in vals.items())
        r_xy = (cfg.get("ekf_hb" if spec.filter == "heading-bias" else "ekf") or {}).get("r_xy_m2")
        why = (f" with its tuned WiFi fix variance r_xy_m2 = {r_xy:g} m2 (sigma {np.sqrt(r_xy):.0f} m)"
               if spec.filter != "tight" and isinstance(r_xy, float | int) else "")
        out.append(f"{m} all but ignores the radio: its normalised innovations (NIS/dof) are "
                   f"{per}, below {RADIO_IGNORED_NIS_PER_DOF} (1 when R matches the errors){why}, "
                   "so its track follows the PDR. The tuning found the radio no help on the "
                   "calibration walk: check the anchor positions and the path-loss fit (pocketnav "
                   "calibrate's output), or compare with the imu method before relying on it.")
    return out


def findings(results: Mapping[str, Any], methods: Sequence[str]) -> list[str]:
    """Everything the report's Findings section lists: :func:`radio_ignored` of the shown filters
    and :func:`pocketnav.tuning.edge_advice` of each tuned configuration."""
    out = radio_ignored(results, methods)
    for key, t in (results.get("tuning") or {}).items():
        if isinstance(t, Mapping) and isinstance(t.get("config"), Mapping):
            out += edge_advice(key, t.get("at_grid_edge") or [], t["config"])
    return out
