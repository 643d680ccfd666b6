"""Compiled MAP search of the GMM ranging: ``argmax_f`` of a 1-D Gaussian mixture, row by row.

The inference half of :class:`pocketnav.rss.gmm.GmmRanging` (:meth:`~GmmRanging.map_feature`):
given each row's conditional mixture of the distance feature (log weights ``log_w``, means ``m``,
variances ``s2``; see the :mod:`pocketnav.rss.gmm` docstring), evaluate it on a grid spanning every
component's ``m_k +- 3 s_k`` (floored at ``f_min``), start from the best grid point and from every
component's mean, climb by the mean-shift fixed point, polish with safeguarded Newton steps, keep the
best. Plain loops compiled by numba (``cache=True``).
"""

from __future__ import annotations

import numpy as np

from pocketnav.jit import njit


@njit(cache=True)
def _mix_ll(f, lw, m, s2, lg):
    """ln sum_k exp(lw_k) N(f | m_k, s2_k) for one row (lg = ln(2 pi s2))."""
    k_n = m.size
    best = -np.inf
    t = np.empty(k_n)
    for k in range(k_n):
        z = f - m[k]
        t[k] = lw[k] - 0.5 * (lg[k] + z * z / s2[k])
        if t[k] > best:
            best = t[k]
    acc = 0.0
    for k in range(k_n):
        acc += np.exp(t[k] - best)
    return best + np.log(acc)


@njit(cache=True)
def _log_terms(f, lw, m, s2, lg, g):
    """In place: ``g[k] = log(w_k N(f; m_k, s2_k))`` of every component; returns their maximum."""
    gmax = -np.inf
    for k in range(m.shape[0]):
        z = f - m[k]
        g[k] = lw[k] - 0.5 * (lg[k] + z * z / s2[k])
        gmax = max(gmax, g[k])
    return gmax


@njit(cache=True)
def _map_kernel(log_w, m, s2, f_min, grid_size, refine_iter):
    """Row-wise MAP of a 1-D Gaussian mixture: grid, then mean-shift + safeguarded Newton from
    every component mean and the best grid point (see the module docstring)."""
    n, k_n = m.shape
    out = np.empty(n)
    lg = np.log(2.0 * np.pi * s2)
    s = np.sqrt(s2)
    g = np.empty(k_n)
    for i in range(n):
        lw = log_w[i]
        mm = m[i]
        lo = np.inf
        hi = -np.inf
        for k in range(k_n):
            lo = min(lo, mm[k] - 3.0 * s[k])
            hi = max(hi, mm[k] + 3.0 * s[k])
        lo = max(lo, f_min)
        hi = max(hi, lo + 1e-9)
        best_f = lo
        best_ll = -np.inf
        for j in range(grid_size):
            f = lo + (hi - lo) * j / (grid_size - 1)
            ll = _mix_ll(f, lw, mm, s2, lg)
            if ll > best_ll:
                best_ll = ll
                best_f = f
        grid_best = best_f
        for st in range(k_n + 1):
            f = grid_best if st == k_n else max(mm[st], f_min)
            for _ in range(refine_iter):
                gmax = _log_terms(f, lw, mm, s2, lg, g)
                num = 0.0
                den = 0.0
                for k in range(k_n):
                    e = np.exp(g[k] - gmax)
                    num += e * mm[k] / s2[k]
                    den += e / s2[k]
                f_new = max(num / den, f_min)
                done = abs(f_new - f) < 1e-12
                f = f_new
                if done:
                    break
            ll = _mix_ll(f, lw, mm, s2, lg)
            for _ in range(4):  # safeguarded Newton polish
                gmax = _log_terms(f, lw, mm, s2, lg, g)
                tot = 0.0
                for k in range(k_n):
                    g[k] = np.exp(g[k] - gmax)
                    tot += g[k]
                d1 = 0.0
                d2 = 0.0
                for k in range(k_n):
                    u1 = -(f - mm[k]) / s2[k]
                    d1 += g[k] / tot * u1
                    d2 += g[k] / tot * (u1 * u1 - 1.0 / s2[k])
                d2 -= d1 * d1
                if not d2 < 0.0:
                    break
                f_new = max(f - d1 / d2, f_min)
                ll_new = _mix_ll(f_new, lw, mm, s2, lg)
                if ll_new >= ll:
                    f = f_new
                    ll = ll_new
                else:
                    break
            if ll > best_ll:
                best_ll = ll
                best_f = f
        out[i] = best_f
    return out
