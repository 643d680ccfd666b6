"""The step-driven EKF of a real venue: hand-held PDR steps, radio position fixes and the building's
own directions, with its RTS smoother.

State ``s = [x, y, b]``: position in the floor frame (m) and a heading bias ``b`` (rad) that the
phone's absolute heading carries indoors (magnetic disturbance, how the phone sits in the hand).

Step ``k`` (length ``L_k``, heading ``psi_k`` = the phone's yaw plus the venue offset)::

    x += L_k cos(psi_k + b),   y += L_k sin(psi_k + b),   b += w_b
    Q_k = G diag((len_frac L_k)^2, psi_var) G^T + diag(0, 0, bias_var)

with ``G`` the Jacobian of the position change in ``(L, psi)``: the length error is a fraction of
the step, the per-step heading noise and the bias random walk are per step.

Position fix ``z`` (a fingerprint kNN position, variance ``r`` per axis): ``H = [I_2, 0]``, gated at
``fix_gate_chi2`` (2 degrees of freedom): a fix whose NIS exceeds it is not used.

Building directions (heuristic drift elimination, Borenstein et al., J. Navigation 62(1), 2009):
corridors run along a few directions ``theta_j`` (modulo pi, learnt from the survey). After a step
taken while walking straight (``straight[k]``: the heading changed by less than the venue's
straightness limit over the last steps), when the corrected heading ``psi_k + b`` is within
``hde_gate_rad`` of some ``theta_j`` or ``theta_j + pi``, that direction is a measurement of the
heading with variance ``hde_var``: ``H = [0, 0, 1]``, innovation ``wrap(theta_j - psi_k - b)``.
``hde_gate_rad = 0`` switches it off. The step's own heading ``psi_k`` (the bias left out) must also
be within ``hde_yaw_gate_rad`` of that axis: a bias that has drifted after a wrong snap (a corridor
off the building's axes) cannot then keep pulling the heading to the wrong axis.

Corridors (map matching on the survey's own paths): the venue keeps the straight segments its survey
walks went along (``segments``: start, unit direction, length, floor). After a straight step, the
nearest segment of the current floor that runs along the walking direction (within
``corridor_dir_tol_rad``, either way) and passes within ``corridor_gate_m`` of the position (its
along-track coordinate inside the segment, ``CORRIDOR_END_M`` beyond its ends allowed) gives a
measurement of the cross-track offset: ``H = [n_x, n_y, 0]`` with ``n`` the segment's normal,
innovation ``-n . (p - a)``, variance ``corridor_sigma_m^2`` (the corridor's half width).
``corridor_gate_m = 0`` switches it off.

The walk's own path (a loop closure on geometry alone): a walker comes back along corridors it
has walked, and the track it made there then was nearer the truth than the dead reckoning now
(errors grow with the distance walked). Every step adds its updated position, heading, position
variance, floor and straightness to ``path``. After a straight step, the nearest earlier step of
the current floor that was itself straight, was taken before the current straight run began (the
run's own steps would only echo the state), ran along the walking direction (within
``corridor_dir_tol_rad``, either way) and lies within ``CORRIDOR_END_M`` along and
``own_path_gate_m`` across of the position gives a measurement of the cross-track offset as a
corridor does: ``H = [n_x, n_y, 0]`` with ``n`` the old step's normal, variance
``corridor_sigma_m^2`` plus that step's own position variance (the mean of its two axes; its
correlation with the state now is left out). ``own_path_gate_m = 0`` switches it off.

:func:`run_venue_ekf` returns the causal estimate after every event (step or fix) and, per step, the
predicted and updated moments the RTS smoother needs (:func:`rts_venue`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pocketnav.jit import njit

FloatArray = NDArray[np.float64]

STEP = 0
FIX = 1
CORRIDOR_END_M = 1.0
PATH_COLUMNS = 7
"""A row of the own path (``VenueEkfRun.path``): x, y, cos and sin of the heading, the position
variance, the floor, 1 where the step was straight (else 0)."""


@dataclass(frozen=True)
class VenueEkfParams:
    """Noise and gates of the venue EKF (module docstring)."""

    len_frac: float = 0.1
    psi_sigma_rad: float = float(np.radians(3.0))
    bias_sigma_rad: float = float(np.radians(0.5))
    bias0_sigma_rad: float = float(np.radians(10.0))
    pos0_sigma_m: float = 1.0
    fix_sigma_m: float = 10.0
    fix_gate_chi2: float = 9.21
    hde_gate_rad: float = float(np.radians(25.0))
    hde_yaw_gate_rad: float = float("inf")
    hde_sigma_rad: float = float(np.radians(5.0))
    corridor_gate_m: float = 0.0
    corridor_sigma_m: float = 1.0
    corridor_dir_tol_rad: float = float(np.radians(10.0))
    knn_radius_m: float = float("inf")
    own_path_gate_m: float = 0.0

    @property
    def takes_fixes(self) -> bool:
        """Whether the filter takes radio fixes: an infinite ``fix_sigma_m`` is the radio off
        (every fix would be gated with no update), which callers may skip computing."""
        return bool(np.isfinite(self.fix_sigma_m))


@dataclass(frozen=True)
class VenueEkfRun:
    """One run: ``t_s``, ``x`` (n, 3), ``P`` (n, 3, 3) after every event; ``kind`` (n,) of each
    event; ``used`` (n,) whether a fix passed its gate; ``nis`` (n,) of fixes (NaN otherwise); and
    per step ``s`` (S,) the event index, predicted ``xp``/``Pp``, Jacobian ``F`` (for the RTS);
    ``path`` (m, :data:`PATH_COLUMNS`) the own path after the run (the ``path`` it was given, then
    one row per step)."""

    t_s: FloatArray
    x: FloatArray
    P: FloatArray
    kind: NDArray[np.int64]
    used: NDArray[np.bool_]
    nis: FloatArray
    step_event: NDArray[np.int64]
    xp: FloatArray
    Pp: FloatArray
    F: FloatArray
    path: FloatArray


@njit(cache=True)
def _wrap(a: float) -> float:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True)
def _axis_offset(dirs, h):  # type: ignore[no-untyped-def]
    """The signed angle from heading ``h`` to the nearest of the directions ``dirs`` taken both
    ways (``theta_j`` or ``theta_j + pi``); 1e9 without directions."""
    best = 1e9
    for q in range(len(dirs)):
        for half in range(2):
            d = _wrap(dirs[q] + half * np.pi - h)
            if abs(d) < abs(best):
                best = d
    return best


@njit(cache=True)
def _predict(P, a, b, c, s, var_len, var_psi, var_bias):  # type: ignore[no-untyped-def]
    """``P <- F P F^T + G diag(var_len, var_psi) G^T + diag(0, 0, var_bias)`` in place, for the
    step's ``F = [[1, 0, a], [0, 1, b], [0, 0, 1]]`` and ``G = [[c, a], [s, b], [0, 0]]``
    (``a = -L sin h``, ``b = L cos h``) written out: no small matrix products to allocate."""
    fp = np.empty((3, 3))
    for q in range(3):
        fp[0, q] = P[0, q] + a * P[2, q]
        fp[1, q] = P[1, q] + b * P[2, q]
        fp[2, q] = P[2, q]
    f = (a, b, 0.0)  # column 2 of F less the identity
    g0 = (c, s, 0.0)
    g1 = (a, b, 0.0)
    for r in range(3):  # the upper triangle, mirrored: P stays exactly symmetric
        for q in range(r, 3):
            v = fp[r, q] + f[q] * fp[r, 2] + var_len * g0[r] * g0[q] + var_psi * g1[r] * g1[q]
            P[r, q] = v
            P[q, r] = v
    P[2, 2] += var_bias


@njit(cache=True)
def _cross_track(x, ax, ay, ux, uy, length):  # type: ignore[no-untyped-def]
    """The signed offset of the position ``x[:2]`` across the line from ``(ax, ay)`` along the unit
    ``(ux, uy)``, where its along-track coordinate lies within ``[-CORRIDOR_END_M, length +
    CORRIDOR_END_M]``; 1e9 elsewhere."""
    rx = x[0] - ax
    ry = x[1] - ay
    along = rx * ux + ry * uy
    if along < -CORRIDOR_END_M or along > length + CORRIDOR_END_M:
        return 1e9
    return -rx * uy + ry * ux


@njit(cache=True)
def _symmetrize(P):  # type: ignore[no-untyped-def]
    """``P <- (P + P^T) / 2`` in place."""
    for r in range(3):
        for q in range(r + 1, 3):
            m = 0.5 * (P[r, q] + P[q, r])
            P[r, q] = m
            P[q, r] = m


@njit(cache=True)
def _update(x, P, h0, h1, h2, innov, var):  # type: ignore[no-untyped-def]
    """The Kalman update of one scalar measurement ``h . s`` with innovation ``innov`` and
    variance ``var``, in place: ``K = P h / (h^T P h + var)``, ``x += K innov``, ``P -= K (P
    h)^T``, then symmetrised, written out (no small arrays to allocate)."""
    ph = np.empty(3)
    for r in range(3):
        ph[r] = P[r, 0] * h0 + P[r, 1] * h1 + P[r, 2] * h2
    S = h0 * ph[0] + h1 * ph[1] + h2 * ph[2] + var
    for r in range(3):
        k = ph[r] / S
        x[r] += k * innov
        for q in range(3):
            P[r, q] -= k * ph[q]
    _symmetrize(P)


@njit(cache=True)
def _update_fix(x, P, r0, r1, a, d, b):  # type: ignore[no-untyped-def]
    """The update by a position fix, in place: ``H = [I_2, 0]``, innovation ``(r0, r1)``,
    ``S^-1 = [[d, -b], [-b, a]]`` (``S = [[a, b], [b, d]] det``), ``K = P H^T S^-1``,
    ``P -= K H P``, symmetrised, written out."""
    k = np.empty((3, 2))
    for r in range(3):
        k[r, 0] = P[r, 0] * d - P[r, 1] * b
        k[r, 1] = -P[r, 0] * b + P[r, 1] * a
    hp = np.empty((2, 3))
    for q in range(3):
        hp[0, q] = P[0, q]
        hp[1, q] = P[1, q]
    for r in range(3):
        x[r] += k[r, 0] * r0 + k[r, 1] * r1
        for q in range(3):
            P[r, q] -= k[r, 0] * hp[0, q] + k[r, 1] * hp[1, q]
    _symmetrize(P)


@njit(cache=True)
def _own_path(path, n_rows, x, P, h, floor, gate, var, tol):  # type: ignore[no-untyped-def]
    """The own-path measurement (module docstring) against ``path[:n_rows]``: ``x`` and ``P``
    updated in place (unchanged when no row matches)."""
    c, s = np.cos(h), np.sin(h)
    reach = gate * gate + CORRIDOR_END_M * CORRIDOR_END_M
    best = gate
    bq = -1
    for q in range(n_rows):
        if path[q, 6] == 0.0 or path[q, 5] != floor:
            continue
        rx = x[0] - path[q, 0]
        ry = x[1] - path[q, 1]
        if rx * rx + ry * ry > reach:
            continue
        if abs(s * path[q, 2] - c * path[q, 3]) > np.sin(tol):  # |sin| of the angle between
            continue
        perp = _cross_track(x, path[q, 0], path[q, 1], path[q, 2], path[q, 3], 0.0)
        if abs(perp) < abs(best):
            best = perp
            bq = q
    if bq >= 0:
        _update(x, P, -path[bq, 3], path[bq, 2], 0.0, -best, var + path[bq, 4])


@njit(cache=True)
def _venue_loop(kind, step_len, step_psi, straight, fix_xy, x0, P0, len_frac, psi_var,  # type: ignore[no-untyped-def]
                bias_var, fix_var, fix_gate, dirs, hde_gate, hde_var, seg, seg_floor, ev_floor,
                corr_gate, corr_var, corr_tol, hde_yaw_gate, own_gate, path0):
    n = len(kind)
    xs = np.empty((n, 3))
    Ps = np.empty((n, 3, 3))
    used = np.zeros(n, dtype=np.bool_)
    nis = np.full(n, np.nan)
    n_steps = 0
    for i in range(n):
        if kind[i] == 0:
            n_steps += 1
    step_event = np.empty(n_steps, dtype=np.int64)
    xps = np.empty((n_steps, 3))
    Pps = np.empty((n_steps, 3, 3))
    Fs = np.empty((n_steps, 3, 3))
    m0 = path0.shape[0]
    path = np.empty((m0 + n_steps, PATH_COLUMNS))
    run0 = 0  # the first row of the current straight run: rows before it may be matched
    for q in range(m0):
        for c in range(PATH_COLUMNS):
            path[q, c] = path0[q, c]
        if path0[q, 6] == 0.0:
            run0 = q
    x = x0.copy()
    P = P0.copy()
    j = 0
    for i in range(n):
        if kind[i] == 0:
            L = step_len[i]
            h = step_psi[i] + x[2]
            c, s = np.cos(h), np.sin(h)
            x[0] += L * c
            x[1] += L * s
            _predict(P, -L * s, L * c, c, s, (len_frac * L) ** 2, psi_var, bias_var)
            step_event[j] = i
            for r in range(3):
                xps[j, r] = x[r]
                for q in range(3):
                    Pps[j, r, q] = P[r, q]
                    Fs[j, r, q] = 1.0 if r == q else 0.0
            Fs[j, 0, 2] = -L * s
            Fs[j, 1, 2] = L * c
            j += 1
            if hde_gate > 0.0 and straight[i]:
                best = _axis_offset(dirs, step_psi[i] + x[2])
                raw = _axis_offset(dirs, step_psi[i])  # the step's own heading, without the bias
                if abs(best) < hde_gate and abs(raw) < hde_yaw_gate:
                    _update(x, P, 0.0, 0.0, 1.0, best, hde_var)
            if corr_gate > 0.0 and straight[i]:
                hh = step_psi[i] + x[2]
                best = corr_gate
                bq = -1
                for q in range(seg.shape[0]):
                    if seg_floor[q] != ev_floor[i]:
                        continue
                    if abs(np.sin(hh - np.arctan2(seg[q, 3], seg[q, 2]))) > np.sin(corr_tol):
                        continue
                    perp = _cross_track(x, seg[q, 0], seg[q, 1], seg[q, 2], seg[q, 3],
                                        seg[q, 4])
                    if abs(perp) < abs(best):
                        best = perp
                        bq = q
                if bq >= 0:
                    _update(x, P, -seg[bq, 3], seg[bq, 2], 0.0, -best, corr_var)
            m = m0 + j - 1  # this step's row
            if not straight[i]:
                run0 = m
            elif own_gate > 0.0:
                _own_path(path, run0, x, P, step_psi[i] + x[2], ev_floor[i], own_gate, corr_var,
                          corr_tol)
            path[m, 0] = x[0]
            path[m, 1] = x[1]
            path[m, 2] = np.cos(step_psi[i] + x[2])
            path[m, 3] = np.sin(step_psi[i] + x[2])
            path[m, 4] = 0.5 * (P[0, 0] + P[1, 1])
            path[m, 5] = ev_floor[i]
            path[m, 6] = 1.0 if straight[i] else 0.0
        else:
            r0 = fix_xy[i, 0] - x[0]
            r1 = fix_xy[i, 1] - x[1]
            S00 = P[0, 0] + fix_var
            S11 = P[1, 1] + fix_var
            S01 = P[0, 1]
            det = S00 * S11 - S01 * S01
            d2 = (S11 * r0 * r0 - 2.0 * S01 * r0 * r1 + S00 * r1 * r1) / det
            nis[i] = d2
            if d2 <= fix_gate:
                used[i] = True
                _update_fix(x, P, r0, r1, S00 / det, S11 / det, S01 / det)
        for r in range(3):
            xs[i, r] = x[r]
            for q in range(3):
                Ps[i, r, q] = P[r, q]
    return xs, Ps, used, nis, step_event, xps, Pps, Fs, path


def run_venue_ekf(t_s: FloatArray, kind: NDArray[np.int64], step_len_m: FloatArray,
                  step_psi_rad: FloatArray, fix_xy_m: FloatArray, x0: FloatArray,
                  directions_rad: FloatArray, straight: NDArray[np.bool_] | None = None,
                  params: VenueEkfParams = VenueEkfParams(), segments: FloatArray | None = None,
                  segment_floor: NDArray[np.int64] | None = None,
                  floor: NDArray[np.int64] | None = None, P0: FloatArray | None = None,
                  path: FloatArray | None = None) -> VenueEkfRun:
    """Run the filter over time-ordered events (module docstring).

    Parameters
    ----------
    t_s : (n,) float
        Event times, non-decreasing.
    kind : (n,) int
        :data:`STEP` or :data:`FIX` per event.
    step_len_m, step_psi_rad : (n,) float
        Step length and heading (read for steps only).
    fix_xy_m : (n, 2) float
        Fix positions (read for fixes only).
    x0 : (3,) float
        Start ``[x, y, b]``.
    directions_rad : (D,) float
        The venue's corridor directions, modulo pi (for the building-direction measurement).
    straight : (n,) bool, optional
        Steps taken while walking straight (default: every step).
    segments : (S, 5) float, optional
        Corridor segments ``[a_x, a_y, u_x, u_y, length]`` (module docstring).
    segment_floor : (S,) int, optional
    floor : (n,) int, optional
        The floor at each event (default: all 0).
    P0 : (3, 3) float, optional
        Start covariance (default: ``diag(pos0_sigma_m^2, pos0_sigma_m^2, bias0_sigma_rad^2)``).
        With ``x0`` and ``P0`` the state after some events, the run continues that filter over the
        next ones (the live tracker's carried state: the same numbers as one run over all).
    path : (m, 7) float, optional
        The own path so far (``VenueEkfRun.path`` of the run before, with ``x0`` and ``P0``);
        default none.
    """
    p = params
    if P0 is None:
        P0 = np.diag([p.pos0_sigma_m ** 2, p.pos0_sigma_m ** 2, p.bias0_sigma_rad ** 2])
    else:
        P0 = np.ascontiguousarray(P0, dtype=float).copy()
        if P0.shape != (3, 3):
            raise ValueError(f"run_venue_ekf: P0 must be (3, 3), got {P0.shape}")
    fix_var = p.fix_sigma_m ** 2 if p.takes_fixes else 1e300
    gate = p.fix_gate_chi2 if p.takes_fixes else -1.0
    kind = np.ascontiguousarray(kind, dtype=np.int64)
    st = np.ones(len(kind), np.bool_) if straight is None else \
        np.ascontiguousarray(straight, dtype=np.bool_)
    path0 = np.zeros((0, PATH_COLUMNS)) if path is None else \
        np.ascontiguousarray(path, dtype=float).reshape(-1, PATH_COLUMNS)
    xs, Ps, used, nis, se, xp, Pp, F, path1 = _venue_loop(
        kind, np.ascontiguousarray(step_len_m, dtype=float),
        np.ascontiguousarray(step_psi_rad, dtype=float), st,
        np.ascontiguousarray(fix_xy_m, dtype=float).reshape(-1, 2),
        np.asarray(x0, dtype=float).copy(), P0, p.len_frac, p.psi_sigma_rad ** 2,
        p.bias_sigma_rad ** 2, fix_var, gate,
        np.ascontiguousarray(np.atleast_1d(directions_rad), dtype=float), p.hde_gate_rad,
        p.hde_sigma_rad ** 2,
        np.zeros((0, 5)) if segments is None else np.ascontiguousarray(segments, dtype=float),
        np.zeros(0, np.int64) if segment_floor is None else
        np.ascontiguousarray(segment_floor, dtype=np.int64),
        np.zeros(len(kind), np.int64) if floor is None else
        np.ascontiguousarray(floor, dtype=np.int64),
        p.corridor_gate_m, p.corridor_sigma_m ** 2, p.corridor_dir_tol_rad,
        p.hde_yaw_gate_rad if np.isfinite(p.hde_yaw_gate_rad) else 1e9, p.own_path_gate_m, path0)
    return VenueEkfRun(np.asarray(t_s, dtype=float), xs, Ps, kind, used, nis, se, xp, Pp, F,
                       path1)


def rts_venue(run: VenueEkfRun) -> tuple[FloatArray, FloatArray]:
    """RTS-smoothed state (n, 3) and covariance (n, 3, 3) at every event of ``run``.

    The smoother runs over the steps (the only predictions; fixes and heading measurements between
    two steps are updates of the same stage): ``C_k = P_k F_{k+1}^T Pp_{k+1}^-1``, ``x^s_k = x_k +
    C_k (x^s_{k+1} - xp_{k+1})``, ``P^s_k = P_k + C_k (P^s_{k+1} - Pp_{k+1}) C_k^T``, with ``x_k``,
    ``P_k`` the filtered moments at the end of stage ``k`` (just before step ``k + 1``). An event
    inside a stage takes its stage's smoothed moments moved by the difference between the
    event's and the stage end's filtered state (events before the first step keep their own)."""
    se = run.step_event
    n = len(run.t_s)
    if not len(se):
        return run.x.copy(), run.P.copy()
    end = np.append(se[1:] - 1, n - 1)  # last event of each stage
    xf, Pf = run.x[end], run.P[end]
    xs, Ps = xf.copy(), Pf.copy()
    for k in range(len(se) - 2, -1, -1):
        C = Pf[k] @ run.F[k + 1].T @ np.linalg.pinv(run.Pp[k + 1])  # a state may be known exactly
        xs[k] = xf[k] + C @ (xs[k + 1] - run.xp[k + 1])
        Ps[k] = Pf[k] + C @ (Ps[k + 1] - run.Pp[k + 1]) @ C.T
    out_x, out_P = run.x.copy(), run.P.copy()
    stage = np.searchsorted(se, np.arange(n), side="right") - 1
    inside = stage >= 0
    out_x[inside] = run.x[inside] + (xs - xf)[stage[inside]]
    out_P[inside] = Ps[stage[inside]]
    return out_x, out_P
