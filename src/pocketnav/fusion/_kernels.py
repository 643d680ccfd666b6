"""The compiled kernels of every filter and the smoother (private; the drivers beside them are
public: :mod:`pocketnav.fusion.ekf`, :mod:`~pocketnav.fusion.ekf_hb`,
:mod:`~pocketnav.fusion.ekf_tc`, :mod:`~pocketnav.fusion.smoother`).

Convention of the package: every ``@njit`` function lives here (and the covariance algebra of
the updates in :mod:`pocketnav.fusion._covariance`), without a leading underscore
(the module is private); a driver validates its inputs in Python and calls them. The streaming
filters call the per-epoch kernels (``predict`` / ``predict_bias_step`` and the ``update_*``), and
every batch run goes through the one loop :func:`run_batch`, which calls the same kernels in the
same order, so a batch run equals the streaming filter fed epoch by epoch, bit for bit.

Names: ``dt_s`` is the time step of a prediction, s; ``gate_chi2`` the innovation gate (a
chi-square threshold on the gated rows' NIS, 0 = off).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from pocketnav.fusion._covariance import joseph_correct, scalar_correct
from pocketnav.jit import njit

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

PAPER, HEADING_BIAS, TIGHT, TIGHT_BIAS = 0, 1, 2, 3
"""The filter of a :func:`run_batch` call: the paper's 4-state EKF (fix + PDR rows), the 5-state
heading-bias EKF, the tightly-coupled EKF (PDR rows then the ranges) and the tightly-coupled EKF
with per-anchor range-bias states."""

N_PAR = 11
"""Length of :func:`run_batch`'s ``par``: ``[gate_chi2 (paper), range_k, range_r0_m2, gate_chi2
(ranges), huber_c, nearest (> 0: by increasing range), min_dist_m, r_v, r_psi, 1 / tau_bias,
sigma_bias^2]``; entries a filter does not use are ignored."""


INLINE: Literal["always"] = "always"
"""Numba's inlining (at its IR, before typing) of the per-epoch kernels into the compiled loops
that call them. A called ``@njit`` function is compiled on its own and its code linked into each
caller, where LLVM optimises and emits it again: every level of the paper EKF's call chain (loop
-> update -> Joseph correction -> ``np.linalg``) repeated the work of the levels below. Inlined,
the loop of a filter is one compiled unit (its first run compiles about half as long; the
arithmetic, and so every result, is the same). The drivers still call these kernels from Python
(each is then compiled alone, as before).

The covariance algebra (:func:`predict` here, the updates' in :mod:`pocketnav.fusion._covariance`)
is written out as loops instead, and is NOT inlined: with ``F @ P @ F.T`` and ``np.linalg.inv``
every loop compiled numba's BLAS and LAPACK bindings (``dot_2``, ``dot_3``, ``inv`` and their
helpers, ~1.5 s of a first run's CPU), and the loops inlined made the paper EKF's loop compile
3.5x longer (14.0 against 4.0 s: LLVM optimises every nest again in the loop); compiled once each
and called, they cost 1.6-1.9 s in all (``docs/first_run.md``)."""


@njit(cache=True, inline=INLINE)
def copy_row(dst: FloatArray, k: int, src: FloatArray) -> None:
    """``dst[k] = src`` for a 2-d ``dst``, element by element: numba's slice assignment compiles
    a shape-mismatch error message (its string formatting) into every kernel that uses it."""
    for i in range(src.shape[0]):
        dst[k, i] = src[i]


@njit(cache=True, inline=INLINE)
def copy_matrix(dst: FloatArray, k: int, src: FloatArray) -> None:
    """``dst[k] = src`` for a 3-d ``dst`` (see :func:`copy_row`)."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[k, i, j] = src[i, j]


@njit(cache=True, inline=INLINE)
def wrap(a: float) -> float:
    # same formula as pocketnav.frames.wrap_angle: (-pi, pi]
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


@njit(cache=True, inline=INLINE)
def wrap_angles(x: FloatArray) -> None:
    """In place: wrap the heading ``x[3]`` and the heading bias ``x[4]`` after a correction."""
    x[3] = wrap(x[3])
    x[4] = wrap(x[4])


@njit(cache=True, inline=INLINE)
def cv_jacobian(x: FloatArray, dt_s: float) -> FloatArray:
    """Jacobian ``F`` of the polar constant-velocity model at ``x`` over ``dt_s`` (states beyond the
    first four: identity rows)."""
    n = x.shape[0]
    v = x[2]
    c = np.cos(x[3])
    s = np.sin(x[3])
    F = np.eye(n)
    F[0, 2] = dt_s * c
    F[0, 3] = -dt_s * v * s
    F[1, 2] = dt_s * s
    F[1, 3] = dt_s * v * c
    return F


@njit(cache=True)
def predict(x: FloatArray, P: FloatArray, dt_s: float, q_per_s: FloatArray) -> None:
    """In place: polar constant-velocity prediction over ``dt_s`` (see module docstring).

    States beyond the first four (the heading-bias variant's bias) are constant (random walk).
    ``F P F^T`` is written out for the Jacobian's four off-identity entries (:func:`cv_jacobian`:
    rows 0 and 1, columns 2 and 3): no matrix product to compile (issue 11, first run)."""
    n = x.shape[0]
    v = x[2]
    c = np.cos(x[3])
    s = np.sin(x[3])
    f02 = dt_s * c
    f03 = -dt_s * v * s
    f12 = dt_s * s
    f13 = dt_s * v * c
    x[0] = x[0] + dt_s * v * c
    x[1] = x[1] + dt_s * v * s
    fp = np.empty((n, n))  # F P
    for j in range(n):
        fp[0, j] = P[0, j] + f02 * P[2, j] + f03 * P[3, j]
        fp[1, j] = P[1, j] + f12 * P[2, j] + f13 * P[3, j]
        for i in range(2, n):
            fp[i, j] = P[i, j]
    Pn = np.empty((n, n))  # (F P) F^T
    for i in range(n):
        Pn[i, 0] = fp[i, 0] + fp[i, 2] * f02 + fp[i, 3] * f03
        Pn[i, 1] = fp[i, 1] + fp[i, 2] * f12 + fp[i, 3] * f13
        for j in range(2, n):
            Pn[i, j] = fp[i, j]
        Pn[i, i] += q_per_s[i] * dt_s
    # keep exactly symmetric
    for i in range(n):
        for j in range(n):
            P[i, j] = 0.5 * (Pn[i, j] + Pn[j, i])


@njit(cache=True, inline=INLINE)
def mask_rows(mask: NDArray[np.bool_]) -> IntArray:
    """The measurement rows in ``mask`` (4 long), in order."""
    m = 0
    for i in range(4):
        if mask[i]:
            m += 1
    idx = np.empty(m, dtype=np.int64)
    k = 0
    for i in range(4):
        if mask[i]:
            idx[k] = i
            k += 1
    return idx


@njit(cache=True, inline=INLINE)
def update_paper(
    x: FloatArray, P: FloatArray, z: FloatArray, R: FloatArray, mask: NDArray[np.bool_],
    gate_chi2: float,
) -> tuple[float, int, int]:
    """In place: Kalman update with H = I restricted to the rows in ``mask``.

    Returns ``(nis, dof, gated)``; ``dof = 0`` (and ``nis = nan``) when no row is used;
    ``gated = 1`` when the position rows were rejected by the NIS gate.
    """
    gated = 0
    if gate_chi2 > 0.0 and mask[0] and mask[1]:
        # position-only innovation test
        dx = z[0] - x[0]
        dy = z[1] - x[1]
        s00 = P[0, 0] + R[0, 0]
        s01 = P[0, 1] + R[0, 1]
        s11 = P[1, 1] + R[1, 1]
        det = s00 * s11 - s01 * s01
        d2 = (s11 * dx * dx - 2.0 * s01 * dx * dy + s00 * dy * dy) / det
        if d2 > gate_chi2:
            mask = mask.copy()
            mask[0] = False
            mask[1] = False
            gated = 1
    idx = mask_rows(mask)
    m = idx.shape[0]
    if m == 0:
        return np.nan, 0, gated
    H = np.zeros((m, 4))
    y = np.empty(m)
    Rm = np.empty((m, m))
    for a in range(m):
        H[a, idx[a]] = 1.0
        r = z[idx[a]] - x[idx[a]]
        if idx[a] == 3:
            r = wrap(r)
        y[a] = r
        for b in range(m):
            Rm[a, b] = R[idx[a], idx[b]]
    nis = joseph_correct(x, P, H, y, Rm)
    x[3] = wrap(x[3])
    return nis, m, gated


@njit(cache=True, inline=INLINE)
def update_hb(x: FloatArray, P: FloatArray, z: FloatArray, R: FloatArray,
               mask: NDArray[np.bool_]) -> tuple[float, int]:
    idx = mask_rows(mask)
    m = idx.shape[0]
    if m == 0:
        return np.nan, 0
    H = np.zeros((m, 5))
    y = np.empty(m)
    Rm = np.empty((m, m))
    for a in range(m):
        i = idx[a]
        H[a, i] = 1.0
        if i == 3:
            H[a, 4] = 1.0
            y[a] = wrap(z[3] - (x[3] + x[4]))
        else:
            y[a] = z[i] - x[i]
        for b in range(m):
            Rm[a, b] = R[i, idx[b]]
    nis = joseph_correct(x, P, H, y, Rm)
    wrap_angles(x)
    return nis, m


@njit(cache=True)
def range_row(x: FloatArray, anchor_xy: FloatArray, i: int, sigma_i: float, range_k: float,
              r0: float, min_dist: float) -> tuple[float, float, float, float]:
    """Range ``i``'s predicted distance ``rho = |p - a_i|``, the position part of its Jacobian
    ``(dx, dy) / max(rho, min_dist)`` and its noise variance ``(range_k sigma_i)^2 + r0``.
    Returns ``(rho, h_x, h_y, r)``."""
    dx = x[0] - anchor_xy[i, 0]
    dy = x[1] - anchor_xy[i, 1]
    rho = np.sqrt(dx * dx + dy * dy)
    rf = max(rho, min_dist)
    return rho, dx / rf, dy / rf, (range_k * sigma_i) ** 2 + r0


@njit(cache=True)
def gate_huber(y: float, s: float, r: float, gate_chi2: float,
               huber_c: float) -> tuple[bool, float]:
    """The gate and Huber decision of one range (residual ``y``, innovation variance ``s``, noise
    variance ``r``) on its NIS ``nu2 = y^2 / s``: rejected when ``gate_chi2 > 0`` and ``nu2 >
    gate_chi2``; else applied, with ``r`` inflated to ``r sqrt(nu2) / huber_c`` when ``huber_c >
    0`` and ``nu2 > huber_c^2``. Returns ``(applied, r_used)``."""
    nu2 = y * y / s
    if gate_chi2 > 0.0 and nu2 > gate_chi2:
        return False, r
    if huber_c > 0.0 and nu2 > huber_c * huber_c:
        return True, r * np.sqrt(nu2) / huber_c
    return True, r


@njit(cache=True)
def update_ranges(
    x: FloatArray, P: FloatArray, anchor_xy: FloatArray, d: FloatArray, sigma: FloatArray,
    range_k: float, r0: float, gate_chi2: float, huber_c: float, nearest: bool,
    min_dist: float, used: NDArray[np.bool_],
) -> tuple[float, int, int]:
    """In place: sequential scalar range updates (see the module docstring).

    ``used[i]`` is set to whether range ``i`` was applied. Returns ``(nis_sum, n_used, n_gated)``.
    """
    m = d.shape[0]
    order = np.argsort(d, kind="mergesort") if nearest else np.arange(m)
    H = np.zeros((1, x.shape[0]))
    y = np.empty(1)
    Rm = np.empty((1, 1))
    nis = 0.0
    n_used = 0
    n_gated = 0
    for j in range(m):
        i = order[j]
        used[i] = False
        rho, H[0, 0], H[0, 1], r = range_row(x, anchor_xy, i, sigma[i], range_k, r0, min_dist)
        y[0] = d[i] - rho
        s = (H[0, 0] * (P[0, 0] * H[0, 0] + P[0, 1] * H[0, 1])
             + H[0, 1] * (P[1, 0] * H[0, 0] + P[1, 1] * H[0, 1]) + r)
        applied, r = gate_huber(y[0], s, r, gate_chi2, huber_c)
        if not applied:
            n_gated += 1
            continue
        Rm[0, 0] = r
        nis += joseph_correct(x, P, H, y, Rm)
        wrap_angles(x)
        used[i] = True
        n_used += 1
    return nis, n_used, n_gated


@njit(cache=True)
def update_pdr(x: FloatArray, P: FloatArray, v: float, psi: float, R4: FloatArray) -> tuple[float, int]:
    """In place: the heading-bias EKF's speed / heading rows (NaN = absent row)."""
    z = np.zeros(4)
    mask = np.zeros(4, dtype=np.bool_)
    if np.isfinite(v):
        z[2] = v
        mask[2] = True
    if np.isfinite(psi):
        z[3] = psi
        mask[3] = True
    return update_hb(x, P, z, R4, mask)


@njit(cache=True)
def epoch_nis(e_pdr: float, rows_pdr: int, e_ranges: float, n_ranges: int) -> tuple[float, int]:
    """The epoch's NIS and degrees of freedom from its PDR rows' and its ranges' (nan, 0 when
    nothing was used)."""
    dof = rows_pdr + n_ranges
    nis = np.nan
    if dof > 0:
        nis = (e_pdr if rows_pdr > 0 else 0.0) + e_ranges
    return nis, dof


@njit(cache=True)
def predict_bias(x: FloatArray, P: FloatArray, dt_s: float, q_per_s: FloatArray,
                         phi: float, q_b: float) -> None:
    """In place: the 5-state prediction (exactly :func:`predict` on the first block), the
    biases' Gauss-Markov decay ``beta+ = phi beta`` with ``Q_b = q_b I``, and the cross block
    ``F5 P_5b phi`` (the full ``F P F^T + Q`` with ``F = diag(F5, phi I)``)."""
    n = x.shape[0]
    F5 = cv_jacobian(x[:5], dt_s)
    x5 = x[:5].copy()
    P5 = P[:5, :5].copy()
    predict(x5, P5, dt_s, q_per_s)
    C = (F5 @ np.ascontiguousarray(P[:5, 5:])) * phi
    for i in range(5):
        x[i] = x5[i]
        for j in range(5):
            P[i, j] = P5[i, j]
        for j in range(5, n):
            P[i, j] = C[i, j - 5]
            P[j, i] = C[i, j - 5]
    phi2 = phi * phi
    for i in range(5, n):
        x[i] = phi * x[i]
        for j in range(5, n):
            P[i, j] = phi2 * P[i, j]
        P[i, i] += q_b


@njit(cache=True)
def predict_bias_step(x: FloatArray, P: FloatArray, dt_s: float, q_per_s: FloatArray,
                       inv_tau: float, var_b: float) -> None:
    """:func:`predict_bias` with ``phi = exp(-dt_s / tau)``, ``q_b = var_b (1 - phi^2)``
    (one compiled place for both drivers, so streaming == batch bit for bit)."""
    phi = np.exp(-dt_s * inv_tau)
    predict_bias(x, P, dt_s, q_per_s, phi, var_b * (1.0 - phi * phi))


@njit(cache=True)
def update_pdr_bias(x: FloatArray, P: FloatArray, v: float, psi: float, r_v: float,
                     r_psi: float) -> tuple[float, int]:
    """In place: the PDR speed and heading rows (``psi_pdr = psi + b``, residual wrapped) as two
    sequential scalar updates (R is diagonal, so this is the joint update of :func:`update_pdr`);
    NaN = absent row. Returns ``(nis, rows)``."""
    nis = 0.0
    m = 0
    if np.isfinite(v):
        nis += scalar_correct(x, P, np.array([2]), np.array([1.0]), v - x[2], r_v)
        wrap_angles(x)
        m += 1
    if np.isfinite(psi):
        nis += scalar_correct(x, P, np.array([3, 4]), np.array([1.0, 1.0]),
                               wrap(psi - (x[3] + x[4])), r_psi)
        wrap_angles(x)
        m += 1
    if m == 0:
        return np.nan, 0
    return nis, m


@njit(cache=True)
def update_ranges_bias(
    x: FloatArray, P: FloatArray, anchor_xy: FloatArray, anchor: IntArray, d: FloatArray,
    sigma: FloatArray, range_k: float, r0: float, gate_chi2: float, huber_c: float, nearest: bool,
    min_dist: float, used: NDArray[np.bool_],
) -> tuple[float, int, int]:
    """:func:`update_ranges` with ``h_i = |p - a_i| + beta_anchor(i)`` (state
    ``5 + anchor[i]``)."""
    m = d.shape[0]
    order = np.argsort(d, kind="mergesort") if nearest else np.arange(m)
    idx = np.array([0, 1, 0])
    hv = np.array([0.0, 0.0, 1.0])
    nis = 0.0
    n_used = 0
    n_gated = 0
    for jj in range(m):
        i = order[jj]
        b = 5 + anchor[i]
        idx[2] = b
        used[i] = False
        rho, hv[0], hv[1], r = range_row(x, anchor_xy, i, sigma[i], range_k, r0, min_dist)
        y = d[i] - rho - x[b]
        s = r
        for a in range(3):
            for c in range(3):
                s += hv[a] * P[idx[a], idx[c]] * hv[c]
        applied, r = gate_huber(y, s, r, gate_chi2, huber_c)
        if not applied:
            n_gated += 1
            continue
        nis += scalar_correct(x, P, idx, hv, y, r)
        wrap_angles(x)
        used[i] = True
        n_used += 1
    return nis, n_used, n_gated


@njit(cache=True)
def rts(xs: FloatArray, Ps: FloatArray, t_s: FloatArray, q_per_s: FloatArray,
                tau_s: FloatArray) -> tuple[FloatArray, FloatArray]:
    n, m = xs.shape
    xsm = xs.copy()
    Psm = Ps.copy()
    for k in range(n - 2, -1, -1):
        dt_s = t_s[k + 1] - t_s[k]
        if dt_s <= 0.0:
            # no prediction between the two epochs (F = I, Q dt_s = 0): the gain is the identity
            # and the later smoothed estimate carries over unchanged
            copy_row(xsm, k, xsm[k + 1])
            copy_matrix(Psm, k, Psm[k + 1])
            continue
        x = xs[k]
        F = cv_jacobian(x, dt_s)
        xp = x.copy()
        xp[0] = x[0] + dt_s * x[2] * np.cos(x[3])
        xp[1] = x[1] + dt_s * x[2] * np.sin(x[3])
        for i in range(4, m):
            if np.isfinite(tau_s[i]):
                phi = np.exp(-dt_s / tau_s[i])
                F[i, i] = phi
                xp[i] = phi * x[i]
        Pp = F @ Ps[k] @ F.T
        for i in range(m):
            if np.isfinite(tau_s[i]):
                Pp[i, i] += q_per_s[i] * tau_s[i] / 2.0 * (1.0 - np.exp(-2.0 * dt_s / tau_s[i]))
            else:
                Pp[i, i] += q_per_s[i] * dt_s
        C = Ps[k] @ F.T @ np.linalg.inv(Pp)
        d = xsm[k + 1] - xp
        d[3] = wrap(d[3])
        if m > 4:
            d[4] = wrap(d[4])
        xn = x + C @ d
        xn[3] = wrap(xn[3])
        if m > 4:
            xn[4] = wrap(xn[4])
        copy_row(xsm, k, xn)
        Pn = Ps[k] + C @ (Psm[k + 1] - Pp) @ C.T
        for i in range(m):
            for j in range(m):
                Psm[k, i, j] = 0.5 * (Pn[i, j] + Pn[j, i])
    return xsm, Psm


@njit(inline="always")
def run_batch(mode, x0, P0, t0_s, t_s, z, R, mask, q_per_s, par, offsets, anchor_xy, anchor,  # noqa: ANN001, ANN201
              d, sigma):
    """The batch loop of every filter: per epoch ``k``, predict over ``t_s[k] - t_prev`` (when
    positive), then the ``mode`` filter's update (:data:`PAPER` ... :data:`TIGHT_BIAS`).

    ``z`` (n, 4), ``R`` and ``mask`` (n, 4) are the loosely-coupled filters' measurements
    (``[x, y, v, psi]``; ``R`` (n, 4, 4)); the tightly-coupled filters read the PDR speed and
    heading from ``z[k, 2]``, ``z[k, 3]`` (NaN = absent) and their PDR covariance from ``R[0]``, and
    the ranges of epoch ``k`` from rows ``offsets[k]:offsets[k + 1]`` of ``anchor_xy``, ``anchor``,
    ``d`` and ``sigma``. ``par``: see :data:`N_PAR`.

    Returns ``(x (n, m), P (n, m, m), nis (n,), dof (n,), gated (n,), n_used (n,), n_gated (n,),
    used (M,))``.

    The skeleton is inlined into one compiled loop per filter (:data:`LOOPS`), where ``mode`` is a
    constant: each filter compiles only its own branch (a first run compiles what it uses).
    """
    n = t_s.shape[0]
    m = x0.shape[0]
    xs = np.empty((n, m))
    Ps = np.empty((n, m, m))
    nis = np.empty(n)
    dof = np.empty(n, dtype=np.int64)
    gated = np.zeros(n, dtype=np.int64)
    n_used = np.zeros(n, dtype=np.int64)
    n_gated = np.zeros(n, dtype=np.int64)
    used = np.zeros(d.shape[0], dtype=np.bool_)
    gate_fix = par[0]
    range_k = par[1]
    r0 = par[2]
    gate_chi2 = par[3]
    huber_c = par[4]
    nearest = par[5] > 0.0
    min_dist = par[6]
    r_v = par[7]
    r_psi = par[8]
    inv_tau = par[9]
    var_b = par[10]
    x = x0.copy()
    P = P0.copy()
    t_prev = t0_s
    for k in range(n):
        dt_s = t_s[k] - t_prev
        if dt_s > 0.0:
            if mode == TIGHT_BIAS:
                predict_bias_step(x, P, dt_s, q_per_s, inv_tau, var_b)
            else:
                predict(x, P, dt_s, q_per_s)
        t_prev = t_s[k]
        if mode == PAPER:
            e, dd, g = update_paper(x, P, z[k], R[k], mask[k], gate_fix)
            gated[k] = g
        elif mode == HEADING_BIAS:
            e, dd = update_hb(x, P, z[k], R[k], mask[k])
        else:
            a = offsets[k]
            b = offsets[k + 1]
            if mode == TIGHT:
                e1, d1 = update_pdr(x, P, z[k, 2], z[k, 3], R[0])
                e2, nu, ng = update_ranges(x, P, anchor_xy[a:b], d[a:b], sigma[a:b], range_k, r0,
                                           gate_chi2, huber_c, nearest, min_dist, used[a:b])
            else:
                e1, d1 = update_pdr_bias(x, P, z[k, 2], z[k, 3], r_v, r_psi)
                e2, nu, ng = update_ranges_bias(x, P, anchor_xy[a:b], anchor[a:b], d[a:b],
                                                sigma[a:b], range_k, r0, gate_chi2, huber_c,
                                                nearest, min_dist, used[a:b])
            e, dd = epoch_nis(e1, d1, e2, nu)
            n_used[k] = nu
            n_gated[k] = ng
        nis[k] = e
        dof[k] = dd
        copy_row(xs, k, x)
        copy_matrix(Ps, k, P)
    return xs, Ps, nis, dof, gated, n_used, n_gated, used


def _compiled_loop(mode: int):  # noqa: ANN202
    """:func:`run_batch` with ``mode`` fixed (a closure constant), compiled and cached on its own:
    one compiled loop per filter, keyed in numba's cache by the closure's value."""

    @njit(cache=True)
    def loop(x0, P0, t0_s, t_s, z, R, mask, q_per_s, par, offsets, anchor_xy, anchor, d, sigma):  # noqa: ANN001, ANN202
        return run_batch(mode, x0, P0, t0_s, t_s, z, R, mask, q_per_s, par, offsets, anchor_xy,
                         anchor, d, sigma)

    return loop


LOOPS = {mode: _compiled_loop(mode) for mode in (PAPER, HEADING_BIAS, TIGHT, TIGHT_BIAS)}
"""The compiled batch loop of each filter: :func:`run_batch` with its ``mode`` fixed."""
