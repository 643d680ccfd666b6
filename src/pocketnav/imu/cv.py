"""Cross-validated choice of the step detector's adaptive thresholds (issue 18).

The thresholds of :mod:`pocketnav.imu.gait` that the data must choose are searched on the small
grid :data:`STEP_GRID` (``swing_rel_amplitude`` x ``min_pitch_amplitude_floor_deg`` x
``stride_lowpass_ratio``; ``step_harmonic_min_corr`` stays at 0: "positively correlated half a
stride later", a boundary with no tuning in it). A unit (an ``oxford_steps`` walk or a
``sp_sw_har`` execution) is scored for every grid point without re-running the attitude filter
(:func:`pocketnav.imu.gait.detect_steps` on its pitch). :func:`leave_group_out` then picks, for
every held-out group (a walk, a subject), the grid point that is best on the OTHER groups and
reports the held-out unit's result at that point: the walk being scored never chooses its own
threshold.

Score of a grid point on the training units: the number of units that pass, then (ties) the
smallest mean ``|count error|`` where one is known (``oxford_steps``), then the grid order
(smaller relative amplitude first, i.e. the threshold closest to the front-pocket one).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from pocketnav.imu.config import ImuConfig

STEP_GRID: tuple[dict[str, float], ...] = tuple(
    {"swing_rel_amplitude": k, "min_pitch_amplitude_floor_deg": f, "stride_lowpass_ratio": r}
    for k, f, r in itertools.product((0.4, 0.5, 0.6, 0.7), (3.0, 4.0, 5.0, 6.0), (1.5, 1.75))
)
"""The candidate values (32 points)."""


def grid_configs(base: ImuConfig = ImuConfig()) -> list[ImuConfig]:
    """``base`` with each :data:`STEP_GRID` point applied."""
    return [replace(base, **g) for g in STEP_GRID]  # type: ignore[arg-type]


def leave_group_out(
    passed: Sequence[Sequence[bool]], groups: Sequence[str],
    abs_error: Sequence[Sequence[float]] | None = None,
) -> list[int]:
    """For each unit, the grid index chosen without the unit's own group.

    Parameters
    ----------
    passed : (U, G) bool
        Unit ``u`` passes at grid point ``g``.
    groups : (U,) str
        The group of each unit (walk id, subject).
    abs_error : (U, G) float, optional
        ``|count error|`` per unit and grid point (NaN where unknown), the tie-breaker.

    Returns
    -------
    list of int
        The chosen grid index per unit.
    """
    ok = np.asarray(passed, dtype=float)
    err = np.zeros_like(ok) if abs_error is None else np.asarray(abs_error, dtype=float)
    grp = np.asarray(groups)
    chosen: dict[str, int] = {}
    for g in dict.fromkeys(grp.tolist()):
        train = grp != g
        n_ok = ok[train].sum(axis=0)
        e = err[train]
        known = np.isfinite(e)
        mean_e = np.where(known.any(axis=0), np.nansum(np.where(known, e, 0.0), axis=0)
                          / np.maximum(known.sum(axis=0), 1), 0.0)
        order = np.lexsort((np.arange(ok.shape[1]), mean_e, -n_ok))
        chosen[g] = int(order[0])
    return [chosen[g] for g in grp.tolist()]


def choice_summary(chosen: Sequence[int]) -> dict[str, Any]:
    """How often each grid point was chosen (``{"swing_rel_amplitude=..": n}``)."""
    out: dict[str, int] = {}
    for i in chosen:
        key = ", ".join(f"{k}={v:g}" for k, v in STEP_GRID[i].items())
        out[key] = out.get(key, 0) + 1
    return out


def plateau_leave_group_out(score: Sequence[Sequence[float]], groups: Sequence[str]) -> list[int]:
    """For each unit, the index of a 1-D threshold grid chosen without the unit's own group: the
    middle of the grid points with the best summed score on the OTHER groups (the plateau's
    centre, i.e. the threshold farthest from where the training units start to fail; used for
    the pocket detector's gait cue, :mod:`pocketnav.imu.pocket`).

    Parameters
    ----------
    score : (U, G) float
        Per unit and grid point (e.g. +1 pocket right, -1 wrong, 0 unknown).
    groups : (U,) str

    Returns
    -------
    list of int
    """
    sc = np.asarray(score, dtype=float)
    grp = np.asarray(groups)
    chosen: dict[str, int] = {}
    for g in dict.fromkeys(grp.tolist()):
        tot = sc[grp != g].sum(axis=0)
        best = np.flatnonzero(tot == tot.max())
        chosen[g] = int(best[(best.size - 1) // 2])
    return [chosen[g] for g in grp.tolist()]
