"""Weighted least-squares multilateration, vectorised over epochs (numba-compiled kernel).

Model (Correa et al. 2016, Sec. 2.4; SPEC "2. RSS processing"): for the ranges ``d_i`` to the
anchors ``a_i`` heard in an epoch, with standard deviations ``sigma_i`` from the ranging model,

    p_hat = argmin_p  sum_i w_i (|p - a_i| - d_i)^2,       w_i = 1 / sigma_i^2

(the ranging sigma grows with distance, so near anchors are trusted more, as the paper's weights
do). Solved by Levenberg-Marquardt (damped Gauss-Newton with Marquardt's diagonal scaling): with
residuals ``e_i = |p - a_i| - d_i`` and Jacobian rows ``J_i = (p - a_i)^T / |p - a_i|``, the step
solves ``(J^T W J + lambda diag(J^T W J)) delta = -J^T W e``; lambda is divided by 10 on an
accepted (cost-decreasing) step and multiplied by 10 on a rejected one; iteration stops when the
step is below ``tol_m`` or after ``max_iter`` iterations. Where the exact Hessian
``J^T W J + sum_i w_i e_i (I - u_i u_i^T) / r_i`` (``u_i`` the unit vector from anchor to fix) is
positive definite it replaces ``J^T W J`` in that system (a damped Newton step): with noisy ranges
the residuals are large and plain Gauss-Newton converges only linearly in flat valleys.

Initial guess: the inverse-variance weighted centroid of the heard anchors and, when the anchor
geometry is not degenerate, the linearised closed-form solution (differences of the squared range
equations, ``2 (a_i - a_1)^T p = |a_i|^2 - |a_1|^2 - d_i^2 + d_1^2`` solved by weighted least
squares, exact for noiseless ranges); both are refined and the lower final cost wins.

Fix covariance: ``C = (J^T W J)^-1`` at the solution. Because the weights are the inverse
*variances* of the ranges (absolute, from the calibrated ranging model) this is the covariance of
the estimate to first order; with ``cov_scale="residual"`` it is multiplied by the reduced
chi-square ``cost / (n - 2)`` (when ``n > 2``) for users who distrust the model's sigmas.

Degenerate geometry (flagged, ``degenerate = True``):

- the anchors are (nearly) collinear: the smallest standard deviation of the distinct anchor
  positions, ``sqrt(lambda_min)`` of their 2x2 scatter matrix, is below
  ``max(min_spread_m, min_spread_ratio * sqrt(lambda_max))``; or
- the directions from the fix to the anchors are (nearly) parallel: ``lambda_min / lambda_max``
  of ``J^T J`` (unit vectors, weights left out) below ``min_geometry_ratio``.

With collinear anchors the ranges cannot tell the two sides of the anchor line apart (mirror
ambiguity) and a start on the line never leaves it (the gradient across the line is zero there).
The solver then starts from the centroid shifted across the line by the weighted mean range, on
the side of ``hint`` (by default the previous non-degenerate fix of the run; with no hint the
side of the line's left normal), so the track stays on the side it came from. The fix is
returned and flagged; if ``J^T W J`` is singular at the end the epoch has no fix (NaN row).

Epochs with fewer than ``min_anchors`` distinct anchors (default 3) have no fix (NaN row); the
counts are returned so that callers report them rather than drop them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import ConfigError, InputError
from pocketnav.jit import njit

DEFAULT_MIN_ANCHORS = 3


@dataclass(frozen=True, eq=False)
class WlsResult:
    """Per-epoch WLS output (E epochs).

    Attributes
    ----------
    xy_m : (E, 2) float
        Fix, m (NaN rows where there is none).
    cov_m2 : (E, 2, 2) float
        Fix covariance, m^2 (NaN where there is no fix).
    n_anchors : (E,) int
        Distinct anchors heard in the epoch.
    degenerate : (E,) bool
        Degenerate geometry (see module docstring); such fixes are still returned.
    converged : (E,) bool
        LM stopped on the step tolerance (not on the iteration limit).
    cost : (E,) float
        Final weighted sum of squared residuals (chi-square), dimensionless.
    n_iter : (E,) int
        LM iterations used.
    """

    xy_m: NDArray[np.float64]
    cov_m2: NDArray[np.float64]
    n_anchors: NDArray[np.int64]
    degenerate: NDArray[np.bool_]
    converged: NDArray[np.bool_]
    cost: NDArray[np.float64]
    n_iter: NDArray[np.int64]

    @property
    def has_fix(self) -> NDArray[np.bool_]:
        return np.isfinite(self.xy_m[:, 0])

    def summary(self) -> dict[str, int]:
        """Epoch counts: total, with a fix, too few anchors, degenerate, not converged."""
        return {
            "epochs": int(self.xy_m.shape[0]),
            "with_fix": int(self.has_fix.sum()),
            "too_few_anchors": int(np.sum(self.n_anchors < DEFAULT_MIN_ANCHORS)),
            "degenerate": int(self.degenerate.sum()),
            "not_converged": int(np.sum(self.has_fix & ~self.converged)),
        }


@njit(cache=True)
def _cost(px, py, ax, ay, d, w):
    c = 0.0
    for i in range(ax.size):
        e = np.hypot(px - ax[i], py - ay[i]) - d[i]
        c += w[i] * e * e
    return c


@njit(cache=True)
def _normal_eq(px, py, ax, ay, d, w):
    """J^T W J ([[a, b], [b, c]]), J^T W e (gx, gy), unweighted J^T J, and the second-order term
    S = sum w e (I - u u^T) / r of the exact Hessian ([[sa, sb], [sb, sc]])."""
    a = b = c = gx = gy = 0.0
    ua = ub = uc = 0.0
    sa = sb = sc = 0.0
    for i in range(ax.size):
        dx = px - ax[i]
        dy = py - ay[i]
        r = np.hypot(dx, dy)
        if r < 1e-12:
            continue
        jx = dx / r
        jy = dy / r
        e = r - d[i]
        a += w[i] * jx * jx
        b += w[i] * jx * jy
        c += w[i] * jy * jy
        gx += w[i] * jx * e
        gy += w[i] * jy * e
        ua += jx * jx
        ub += jx * jy
        uc += jy * jy
        q = w[i] * e / r
        sa += q * (1.0 - jx * jx)
        sb -= q * jx * jy
        sc += q * (1.0 - jy * jy)
    return a, b, c, gx, gy, ua, ub, uc, sa, sb, sc


@njit(cache=True)
def _lm(px, py, ax, ay, d, w, max_iter, tol_m):
    """Levenberg-Marquardt from (px, py); returns x, y, cost, iterations, converged."""
    lam = 1e-3
    cost = _cost(px, py, ax, ay, d, w)
    it = 0
    converged = False
    while it < max_iter:
        it += 1
        a, b, c, gx, gy, _, _, _, sa, sb, sc = _normal_eq(px, py, ax, ay, d, w)
        # exact Hessian (Gauss-Newton + second-order term) where it is positive definite: Newton
        # steps converge quadratically in the flat valleys of large-residual epochs, where pure
        # Gauss-Newton crawls; elsewhere the Gauss-Newton matrix
        ha, hb, hc = a + sa, b + sb, c + sc
        if ha > 0.0 and ha * hc - hb * hb > 1e-12 * (ha * hc + 1e-300):
            a, b, c = ha, hb, hc
        accepted = False
        step = 0.0
        while lam < 1e12:
            aa = a * (1.0 + lam) + 1e-12
            cc = c * (1.0 + lam) + 1e-12
            det = aa * cc - b * b
            if det <= 0.0:
                lam *= 10.0
                continue
            sx = -(cc * gx - b * gy) / det
            sy = -(aa * gy - b * gx) / det
            nx = px + sx
            ny = py + sy
            nc = _cost(nx, ny, ax, ay, d, w)
            if nc <= cost:
                px = nx
                py = ny
                step = np.hypot(sx, sy)
                cost = nc
                lam = max(lam * 0.1, 1e-12)
                accepted = True
                break
            lam *= 10.0
        if not accepted:
            converged = True  # no decreasing step exists at machine precision: a minimum
            break
        if step < tol_m:
            converged = True
            break
    return px, py, cost, it, converged


@njit(cache=True)
def _first_occurrence(ids):
    """``first[i]``: ``ids[i]`` is not in ``ids[:i]`` (each distinct anchor of an epoch once)."""
    m = ids.shape[0]
    first = np.ones(m, dtype=np.bool_)
    for i in range(m):
        for j in range(i):
            if ids[j] == ids[i]:
                first[i] = False
                break
    return first


@njit(cache=True)
def _wls_csr(offsets, anchor, ax_all, ay_all, d_all, s_all, hint_x, hint_y, use_prev_hint,
             min_anchors, max_iter, tol_m, min_spread_m, min_spread_ratio, min_geometry_ratio,
             residual_scale):
    n_ep = offsets.size - 1
    out_xy = np.full((n_ep, 2), np.nan)
    out_cov = np.full((n_ep, 2, 2), np.nan)
    n_anc = np.zeros(n_ep, np.int64)
    degen = np.zeros(n_ep, np.bool_)
    conv = np.zeros(n_ep, np.bool_)
    cost_out = np.full(n_ep, np.nan)
    n_it = np.zeros(n_ep, np.int64)
    last_x = np.nan
    last_y = np.nan
    for e in range(n_ep):
        i0 = offsets[e]
        i1 = offsets[e + 1]
        m = i1 - i0
        if m == 0:
            continue
        ax = ax_all[i0:i1]
        ay = ay_all[i0:i1]
        d = d_all[i0:i1]
        w = 1.0 / (s_all[i0:i1] * s_all[i0:i1])
        # distinct anchors and their scatter
        ids = anchor[i0:i1]
        first = _first_occurrence(ids)
        nd = 0
        mx = 0.0
        my = 0.0
        for i in range(m):
            if first[i]:
                nd += 1
                mx += ax[i]
                my += ay[i]
        n_anc[e] = nd
        if nd < min_anchors:
            continue
        mx /= nd
        my /= nd
        sxx = sxy = syy = 0.0
        for i in range(m):
            if first[i]:
                sxx += (ax[i] - mx) ** 2
                sxy += (ax[i] - mx) * (ay[i] - my)
                syy += (ay[i] - my) ** 2
        sxx /= nd
        sxy /= nd
        syy /= nd
        tr = sxx + syy
        disc = np.sqrt(max((sxx - syy) ** 2 / 4.0 + sxy * sxy, 0.0))
        l_max = tr / 2.0 + disc
        l_min = max(tr / 2.0 - disc, 0.0)
        collinear = np.sqrt(l_min) < max(min_spread_m, min_spread_ratio * np.sqrt(l_max))
        # weighted centroid and mean range
        sw = 0.0
        cx = 0.0
        cy = 0.0
        dm = 0.0
        for i in range(m):
            sw += w[i]
            cx += w[i] * ax[i]
            cy += w[i] * ay[i]
            dm += w[i] * d[i]
        cx /= sw
        cy /= sw
        dm /= sw
        if collinear:
            # principal direction (ux, uy) and its left normal (-uy, ux)
            if abs(sxy) > 1e-300 or sxx >= syy:
                ux = l_max - syy
                uy = sxy
                if abs(ux) < 1e-300 and abs(uy) < 1e-300:
                    ux = 1.0
                    uy = 0.0
            else:
                ux = 0.0
                uy = 1.0
            nu = np.hypot(ux, uy)
            nx = -uy / nu
            ny = ux / nu
            hx = hint_x[e]
            hy = hint_y[e]
            if use_prev_hint and not np.isfinite(hx):
                hx = last_x
                hy = last_y
            side = 1.0
            if np.isfinite(hx) and (hx - cx) * nx + (hy - cy) * ny < 0.0:
                side = -1.0
            x0 = cx + side * dm * nx
            y0 = cy + side * dm * ny
            px, py, c0, it, cv = _lm(x0, y0, ax, ay, d, w, max_iter, tol_m)
        else:
            px, py, c0, it, cv = _lm(cx, cy, ax, ay, d, w, max_iter, tol_m)
            # linearised closed form: rows i vs the first distinct anchor
            a11 = a12 = a22 = b1 = b2 = 0.0
            k1 = ax[0] * ax[0] + ay[0] * ay[0] - d[0] * d[0]
            for i in range(1, m):
                if ids[i] == ids[0]:
                    continue
                gx = 2.0 * (ax[i] - ax[0])
                gy = 2.0 * (ay[i] - ay[0])
                rhs = ax[i] * ax[i] + ay[i] * ay[i] - d[i] * d[i] - k1
                wi = 1.0 / (1.0 / w[i] + 1.0 / w[0])
                a11 += wi * gx * gx
                a12 += wi * gx * gy
                a22 += wi * gy * gy
                b1 += wi * gx * rhs
                b2 += wi * gy * rhs
            det = a11 * a22 - a12 * a12
            if det > 1e-12 * (a11 * a22 + 1e-300):
                lx = (a22 * b1 - a12 * b2) / det
                ly = (a11 * b2 - a12 * b1) / det
                qx, qy, c1, it1, cv1 = _lm(lx, ly, ax, ay, d, w, max_iter, tol_m)
                if c1 < c0:
                    px, py, c0, cv = qx, qy, c1, cv1
                it += it1
        a, b, c, _, _, ua, ub, uc, _, _, _ = _normal_eq(px, py, ax, ay, d, w)
        det = a * c - b * b
        n_it[e] = it
        if not (det > 1e-12 * (a * c + 1e-300)) or not np.isfinite(px):
            degen[e] = True
            continue
        scale = 1.0
        if residual_scale and m > 2:
            scale = c0 / (m - 2)
        out_xy[e, 0] = px
        out_xy[e, 1] = py
        out_cov[e, 0, 0] = scale * c / det
        out_cov[e, 0, 1] = -scale * b / det
        out_cov[e, 1, 0] = -scale * b / det
        out_cov[e, 1, 1] = scale * a / det
        # geometry of the directions (unweighted unit vectors)
        tru = ua + uc
        dsc = np.sqrt(max((ua - uc) ** 2 / 4.0 + ub * ub, 0.0))
        g_max = tru / 2.0 + dsc
        g_min = max(tru / 2.0 - dsc, 0.0)
        degen[e] = collinear or g_min < min_geometry_ratio * g_max
        conv[e] = cv
        cost_out[e] = c0
        if not degen[e]:
            last_x = px
            last_y = py
    return out_xy, out_cov, n_anc, degen, conv, cost_out, n_it


def wls_csr(
    offsets: ArrayLike,
    anchor: ArrayLike,
    anchor_xy_m: ArrayLike,
    d_m: ArrayLike,
    sigma_d_m: ArrayLike,
    hint_xy_m: ArrayLike | None = None,
    use_previous_fix_as_hint: bool = True,
    min_anchors: int = DEFAULT_MIN_ANCHORS,
    max_iter: int = 50,
    tol_m: float = 1e-7,
    min_spread_m: float = 0.5,
    min_spread_ratio: float = 0.05,
    min_geometry_ratio: float = 1e-3,
    cov_scale: str = "model",
) -> WlsResult:
    """WLS fixes for E epochs given their ranges in compressed (CSR) layout.

    Parameters
    ----------
    offsets : (E + 1,) int
        Ranges of epoch ``e`` are rows ``offsets[e]:offsets[e + 1]``.
    anchor : (R,) int
        Anchor id of each range (ranges to the same anchor count once in ``n_anchors``).
    anchor_xy_m : (R, 2) float
        Anchor position of each range, m.
    d_m, sigma_d_m : (R,) float
        Range and its standard deviation, m (sigma > 0).
    hint_xy_m : (E, 2) float or None
        Side of the anchor line for collinear epochs (NaN rows: none).
    use_previous_fix_as_hint : bool
        Use the previous non-degenerate fix where ``hint_xy_m`` is NaN (epochs are processed in
        order).
    min_anchors : int
        Distinct anchors needed for a fix (>= 3 for 2-D).
    max_iter, tol_m : int, float
        LM iteration limit and step tolerance, m.
    min_spread_m, min_spread_ratio, min_geometry_ratio : float
        Degeneracy thresholds (module docstring).
    cov_scale : {"model", "residual"}
        Covariance scaling (module docstring).

    Returns
    -------
    WlsResult
    """
    if cov_scale not in ("model", "residual"):
        raise ConfigError(f"cov_scale must be 'model' or 'residual', got {cov_scale!r}")
    if int(min_anchors) < 3:
        raise ConfigError(f"min_anchors must be >= 3 for a 2-D fix, got {min_anchors!r}")
    off = np.ascontiguousarray(offsets, dtype=np.int64)
    anc = np.ascontiguousarray(anchor, dtype=np.int64)
    xy = np.ascontiguousarray(anchor_xy_m, dtype=np.float64).reshape(-1, 2)
    d = np.ascontiguousarray(d_m, dtype=np.float64).ravel()
    s = np.ascontiguousarray(sigma_d_m, dtype=np.float64).ravel()
    r = d.size
    if off.ndim != 1 or off.size < 1 or off[0] != 0 or off[-1] != r or np.any(np.diff(off) < 0):
        raise InputError("wls: offsets must start at 0, be non-decreasing and end at the number of ranges")
    if not (anc.size == r and xy.shape[0] == r and s.size == r):
        raise InputError(f"wls: anchor, anchor_xy_m, sigma_d_m must have {r} rows like d_m")
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(xy)) and np.all(np.isfinite(s))):
        raise InputError("wls: ranges, sigmas and anchor positions must be finite")
    if np.any(s <= 0):
        raise InputError("wls: sigma_d_m must be > 0")
    n_ep = off.size - 1
    if hint_xy_m is None:
        hint = np.full((n_ep, 2), np.nan)
    else:
        hint = np.ascontiguousarray(hint_xy_m, dtype=np.float64)
        if hint.shape != (n_ep, 2):
            raise InputError(f"wls: hint_xy_m must have shape ({n_ep}, 2), got {hint.shape}")
    res = _wls_csr(off, anc, np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), d, s,
                   np.ascontiguousarray(hint[:, 0]), np.ascontiguousarray(hint[:, 1]),
                   bool(use_previous_fix_as_hint), int(min_anchors), int(max_iter), float(tol_m),
                   float(min_spread_m), float(min_spread_ratio), float(min_geometry_ratio),
                   cov_scale == "residual")
    return WlsResult(*res)


def wls(
    anchor_xy_m: ArrayLike,
    d_m: ArrayLike,
    sigma_d_m: ArrayLike | None = None,
    **kwargs: object,
) -> WlsResult:
    """WLS fixes for E epochs given padded arrays (NaN range = anchor not heard).

    Parameters
    ----------
    anchor_xy_m : (E, M, 2) or (M, 2) float
        Anchor positions per epoch (or the same M anchors for every epoch), m.
    d_m : (E, M) float
        Ranges, m; NaN where the anchor was not heard in that epoch.
    sigma_d_m : (E, M) float or None
        Range standard deviations, m (None: all 1 m, i.e. unweighted).
    **kwargs
        Passed to :func:`wls_csr`.

    Returns
    -------
    WlsResult
    """
    d = np.asarray(d_m, dtype=float)
    if d.ndim == 1:
        d = d[None, :]
    n_ep, m = d.shape
    a = np.asarray(anchor_xy_m, dtype=float)
    if a.ndim == 2:
        a = np.broadcast_to(a, (n_ep, m, 2))
    if a.shape != (n_ep, m, 2):
        raise InputError(f"wls: anchor_xy_m must be (E, M, 2) = ({n_ep}, {m}, 2), got {a.shape}")
    s = np.ones_like(d) if sigma_d_m is None else np.asarray(sigma_d_m, dtype=float).reshape(d.shape)
    heard = np.isfinite(d)
    offsets = np.concatenate([[0], np.cumsum(heard.sum(axis=1))])
    ids = np.broadcast_to(np.arange(m), (n_ep, m))
    return wls_csr(offsets, ids[heard], a[heard], d[heard], s[heard], **kwargs)  # type: ignore[arg-type]
