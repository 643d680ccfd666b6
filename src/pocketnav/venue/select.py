"""The one-standard-error rule of the venue build's leave-route-out (:mod:`pocketnav.venue.build`,
module docstring): the best setting by its pooled competition score, the standard error of that
score from a bootstrap of whole routes, and the simplest setting within one standard error of the
best (Breiman et al. 1984; Hastie et al., *Elements of Statistical Learning*, 7.10). The heading
stage's variant (:func:`one_se_heading`) scores each heading option by its best row."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from pocketnav.errors import InputError

SE_BOOTSTRAP = 200
"""Bootstrap draws (of whole routes) for the standard error of the best setting's score."""


def one_se(errs: dict[tuple[Any, ...], list[tuple[str, dict[str, Any]]]],
           table: list[dict[str, Any]], rts: Sequence[str]) -> tuple[int, int, float]:
    """The best row of ``table`` (lowest pooled p75), the chosen one (the fewest parts within one
    standard error of the best, :func:`n_parts`) and the standard error; ``errs`` holds the
    per-walk errors of the rows in the same order."""
    ok, best, se = best_row(errs, table, rts)
    within = [i for i in ok if table[i]["p75_m"] <= table[best]["p75_m"] + se]
    return best, min(within, key=lambda i: (n_parts(table[i]), table[i]["p75_m"])), se


def best_row(errs: dict[tuple[Any, ...], list[tuple[str, dict[str, Any]]]],
             table: list[dict[str, Any]], rts: Sequence[str]) -> tuple[list[int], int, float]:
    """The scored rows of ``table``, the best (lowest pooled p75; ties: the first in grid order)
    and its standard error (:func:`route_bootstrap_se`)."""
    ok = [i for i, r in enumerate(table) if r["p75_m"] is not None]
    if not ok:
        raise InputError("venue build: no setting could be scored in the leave-route-out")
    best = min(ok, key=lambda i: table[i]["p75_m"])
    by_walk = list(errs.values())[best]
    return ok, best, route_bootstrap_se([e for _, e in by_walk], [r for r, _ in by_walk], rts)


def one_se_heading(errs: dict[tuple[Any, ...], list[tuple[str, dict[str, Any]]]],
                   table: list[dict[str, Any]], rts: Sequence[str]) -> tuple[int, int, float]:
    """:func:`one_se` for the heading stage, whose output is the step heading and the noise
    pair only: the step-model, gate and corridor settings of its rows are chosen again by the
    second stage, so they are profiled out. Each heading option (time constant, gyro threshold,
    noise pair) scores its best row, and the one-standard-error rule picks among the options
    (the blend its one part; levels by the lower score). Counting the other rows' parts instead
    let a setting that the second stage does not keep decide the heading: route 24's fold took
    the yaw because, with one step-length constant instead of one per phone, the yaw scored
    lowest, while its best row (and the best with the gyro) was the gyro heading."""
    ok, best, se = best_row(errs, table, rts)
    option_best: dict[tuple[Any, ...], int] = {}
    for i in ok:  # grid order: the first of equal scores stays
        key = (table[i]["heading_tau_s"], table[i]["heading_gyro_dps"],
               tuple(table[i]["heading_noise_deg"]))
        if key not in option_best or table[i]["p75_m"] < table[option_best[key]]["p75_m"]:
            option_best[key] = i
    within = [i for i in option_best.values() if table[i]["p75_m"] <= table[best]["p75_m"] + se]
    return best, min(within, key=lambda i: (int(table[i]["heading_tau_s"] > 0),
                                            table[i]["p75_m"])), se


def n_parts(setting: dict[str, Any]) -> int:
    """How many optional parts of the fused filter a :func:`pocketnav.venue.build.choose_settings` row switches on.
    The step heading's source (the yaw or the gyro, ``heading_gyro_dps``) is a level, not a
    part: one heading either way, so within one standard error the lower score decides (the
    blend of the two, ``heading_tau_s``, adds a part)."""
    return (int(setting["hde_gate_deg"] > 0) + int(setting["fix_sigma_m"] is not None)
            + int(setting["fix_sigma_m"] is not None and setting["knn_radius_m"] is not None)
            + int(setting["corridor_gate_m"] > 0) + int(setting.get("own_path_gate_m", 0.0) > 0)
            + int(bool(setting["per_device_k"]))
            + int(setting.get("heading_tau_s", 0.0) > 0))


def route_bootstrap_se(errors: Sequence[dict[str, Any]], labels: Sequence[str],
                       rts: Sequence[str], n: int = SE_BOOTSTRAP, seed: int = 0) -> float:
    """Standard error of the pooled p75 of per-walk ``errors`` (one per walk, walk ``i`` of route
    ``labels[i]``), from ``n`` bootstrap draws of whole routes (``rts``) with a fixed seed."""
    by = {r: np.concatenate([e["error_m"] for e, lab in zip(errors, labels, strict=True)
                             if lab == r]) for r in rts}
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(n):
        x = np.concatenate([by[rts[j]] for j in rng.integers(0, len(rts), len(rts))])
        x = x[np.isfinite(x)]
        if len(x):
            draws.append(float(np.quantile(x, 0.75, method="hazen")))
    return float(np.std(draws, ddof=1)) if len(draws) > 1 else 0.0



__all__ = ["SE_BOOTSTRAP", "best_row", "n_parts", "one_se", "one_se_heading", "route_bootstrap_se"]
