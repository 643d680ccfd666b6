"""RSS block: compiled WLS against scipy.optimize.least_squares, GMM fit on 50,000 points.

- ``bench_wls_vs_scipy``: 2,000 epochs of 3-8 anchors with noisy ranges (sigma = 1 m + 20 % of d).
  Ours: :func:`pocketnav.rss.wls_csr` (numba; weighted centroid + linearised starts, LM, the
  covariance and the degeneracy checks included). Baseline: ``scipy.optimize.least_squares``
  (``method="lm"``, the same whitened residuals) per epoch from the same two starts, keeping the
  lower cost, as our kernel does. Agreement: the maximum position difference over the epochs
  that are not flagged degenerate (in collinear epochs our kernel deliberately starts on the side
  of the previous fix / a hint instead, so the two may pick different mirror solutions).
- ``bench_gmm_fit_50k``: :class:`pocketnav.rss.GmmRanging` on 50,000 (phone RSS, watch RSS,
  log10 d) points with the number of components chosen by BIC over 1..6 (on a 10,000-point
  subsample, then the chosen number on all points). Target: <= 2 s. Baseline: scikit-learn's
  ``GaussianMixture`` with default settings (k-means init, default threads) fitted with the same
  chosen number of components on the same 50,000 points: one fit, no model selection.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from sklearn.mixture import GaussianMixture

from pocketnav.rss import GmmRanging, wls_csr

from run import best_of


def _epochs(n_ep: int = 2000, seed: int = 0):
    rng = np.random.default_rng(seed)
    m = rng.integers(3, 9, n_ep)
    offsets = np.concatenate([[0], np.cumsum(m)])
    anc_xy = rng.uniform(0, 60, (offsets[-1], 2))
    p = rng.uniform(10, 50, (n_ep, 2))
    ep = np.repeat(np.arange(n_ep), m)
    d_true = np.hypot(*(anc_xy - p[ep]).T)
    sig = 1.0 + 0.2 * d_true
    d = np.abs(d_true + rng.normal(0, 1, d_true.size) * sig)
    anchor = np.concatenate([np.arange(k) for k in m])
    return offsets, anchor, anc_xy, d, sig


def _scipy_wls(offsets, anc_xy, d, sig):
    out = np.full((offsets.size - 1, 2), np.nan)
    for e in range(offsets.size - 1):
        sl = slice(offsets[e], offsets[e + 1])
        a, de, s = anc_xy[sl], d[sl], sig[sl]
        w = 1.0 / s**2

        def res(x, a=a, de=de, s=s):
            return (np.hypot(x[0] - a[:, 0], x[1] - a[:, 1]) - de) / s

        starts = [np.sum(w[:, None] * a, axis=0) / w.sum()]
        g = 2.0 * (a[1:] - a[0])
        rhs = np.sum(a[1:] ** 2, axis=1) - de[1:] ** 2 - (np.sum(a[0] ** 2) - de[0] ** 2)
        wl = 1.0 / (s[1:] ** 2 + s[0] ** 2)
        nm = (g * wl[:, None]).T @ g
        if np.linalg.det(nm) > 1e-12 * nm[0, 0] * nm[1, 1]:
            starts.append(np.linalg.solve(nm, (g * wl[:, None]).T @ rhs))
        best = None
        for x0 in starts:
            r = least_squares(res, x0, method="lm", xtol=1e-10, ftol=1e-10)
            if best is None or r.cost < best.cost:
                best = r
        out[e] = best.x
    return out


def bench_wls_vs_scipy() -> dict:
    offsets, anchor, anc_xy, d, sig = _epochs()
    n_ep = offsets.size - 1
    ours_res = wls_csr(offsets, anchor, anc_xy, d, sig, use_previous_fix_as_hint=False,
                       tol_m=1e-9)  # compile outside the timing
    ours = best_of(lambda: wls_csr(offsets, anchor, anc_xy, d, sig, use_previous_fix_as_hint=False,
                                   tol_m=1e-9), repeat=5)
    base_xy = _scipy_wls(offsets, anc_xy, d, sig)
    base = best_of(lambda: _scipy_wls(offsets, anc_xy, d, sig), repeat=1)
    ok = ours_res.has_fix & ~ours_res.degenerate
    diff = np.abs(ours_res.xy_m[ok] - base_xy[ok]).max(axis=1)
    return {"name": "rss.wls_2000_epochs", "ours_s": ours, "baseline": "scipy least_squares lm",
            "baseline_s": base, "target": ">= 30x", "met": bool(base / ours >= 30.0),
            "epochs": int(n_ep), "ours_per_epoch_us": 1e6 * ours / n_ep,
            "max_position_diff_m": float(diff.max()),
            "epochs_diff_over_1mm": int(np.sum(diff > 1e-3)), "epochs_compared": int(ok.sum())}


def _gmm_points(n: int = 50_000, seed: int = 1):
    rng = np.random.default_rng(seed)
    d = 10 ** rng.uniform(0.0, 1.7, n)
    shadow = rng.normal(0, 4.0, n)
    pp = -45 - 22 * np.log10(d) + shadow + rng.normal(0, 3.0, n)
    pw = -48 - 20 * np.log10(d) + shadow + rng.normal(0, 4.0, n)
    return np.column_stack([pp, pw]), d


def bench_gmm_fit_50k() -> dict:
    r, d = _gmm_points()
    g = GmmRanging(n_components=None, max_components=6)
    g.fit(r, d)
    k = g.n_components_
    ours = best_of(lambda: GmmRanging(n_components=None, max_components=6).fit(r, d), repeat=3)
    x = np.column_stack([r, np.log10(d)])
    base = best_of(lambda: GaussianMixture(n_components=k).fit(x), repeat=3)
    return {"name": "rss.gmm_fit_50k_bic", "ours_s": ours,
            "baseline": f"sklearn GaussianMixture default, k={k}", "baseline_s": base,
            "target": "<= 2 s", "met": bool(ours <= 2.0), "n_components": int(k),
            "points": int(x.shape[0])}


BENCHMARKS = [bench_wls_vs_scipy, bench_gmm_fit_50k]
