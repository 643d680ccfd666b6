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

Score of a grid point on the training units: the number of units that pass; then (ties) the
flatness of the optimum around it, with :data:`STEP_NEIGHBOURS`: the mean number of passes over
the point and its neighbours on the grid, then the mean over them of the mean ``|count error|``
where one is known (``oxford_steps``); then the grid order (smaller relative amplitude first,
i.e. the threshold closest to the front-pocket one). The flatness is the 3-D form of the plateau
centre that :func:`plateau_leave_group_out` takes on a 1-D grid: when one training walk decides a
fold (an ``oxford_steps`` back walk, whose count is the only one the grid moves), a point at the
edge of the region where it counts right is the choice a walk of another gait falls off first.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from pocketnav.imu.config import ImuConfig

STEP_AXES: dict[str, tuple[float, ...]] = {
    "swing_rel_amplitude": (0.4, 0.5, 0.6, 0.7),
    "min_pitch_amplitude_floor_deg": (3.0, 4.0, 5.0, 6.0),
    "stride_lowpass_ratio": (1.5, 1.75),
}
"""The values of each threshold the grid crosses."""

STEP_GRID: tuple[dict[str, float], ...] = tuple(
    dict(zip(STEP_AXES, values, strict=True)) for values in itertools.product(*STEP_AXES.values()))
"""The candidate values (32 points), the last axis fastest."""


def grid_neighbours(axes: Sequence[int]) -> tuple[tuple[int, ...], ...]:
    """For the grid ``itertools.product`` makes of axes of ``axes`` values each: every point's
    neighbourhood, the indices of the points at most one step away along every axis (itself
    included; a box of up to 3 x 3 x ... points, cut at the grid's edges)."""
    idx = np.array(list(itertools.product(*(range(n) for n in axes))), dtype=np.int64)
    return tuple(tuple(np.flatnonzero(np.all(np.abs(idx - p) <= 1, axis=1)).tolist())
                 for p in idx)


STEP_NEIGHBOURS = grid_neighbours([len(v) for v in STEP_AXES.values()])
""":func:`grid_neighbours` of :data:`STEP_GRID`, for :func:`leave_group_out`'s flatness."""


def grid_configs(base: ImuConfig = ImuConfig()) -> list[ImuConfig]:
    """``base`` with each :data:`STEP_GRID` point applied."""
    return [replace(base, **g) for g in STEP_GRID]  # type: ignore[arg-type]


def leave_group_out(
    passed: Sequence[Sequence[bool]], groups: Sequence[str],
    abs_error: Sequence[Sequence[float]] | None = None,
    neighbours: Sequence[Sequence[int]] | None = None,
) -> list[int]:
    """For each unit, the grid index chosen without the unit's own group (module docstring).

    Parameters
    ----------
    passed : (U, G) bool
        Unit ``u`` passes at grid point ``g``.
    groups : (U,) str
        The group of each unit (walk id, subject).
    abs_error : (U, G) float, optional
        ``|count error|`` per unit and grid point (NaN where unknown), the tie-breaker.
    neighbours : (G,) sequences of int, optional
        Each grid point's neighbourhood (:data:`STEP_NEIGHBOURS` for :data:`STEP_GRID`), over which
        ties are broken by the flatness; None: each point alone (the passes, then its own mean
        error).

    Returns
    -------
    list of int
        The chosen grid index per unit.
    """
    ok = np.asarray(passed, dtype=float)
    err = np.zeros_like(ok) if abs_error is None else np.asarray(abs_error, dtype=float)
    grp = np.asarray(groups)
    n_grid = ok.shape[1]
    nb = [[i] for i in range(n_grid)] if neighbours is None else [list(v) for v in neighbours]
    if len(nb) != n_grid:
        raise ValueError(f"leave_group_out: {len(nb)} neighbourhoods for a grid of {n_grid} "
                         "points")
    chosen: dict[str, int] = {}
    for g in dict.fromkeys(grp.tolist()):
        train = grp != g
        n_ok = ok[train].sum(axis=0)
        e = err[train]
        known = np.isfinite(e)
        mean_e = np.where(known.any(axis=0), np.nansum(np.where(known, e, 0.0), axis=0)
                          / np.maximum(known.sum(axis=0), 1), 0.0)
        flat_ok = np.array([n_ok[v].mean() for v in nb])
        flat_e = np.array([mean_e[v].mean() for v in nb])
        order = np.lexsort((np.arange(n_grid), flat_e, -flat_ok, -n_ok))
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
