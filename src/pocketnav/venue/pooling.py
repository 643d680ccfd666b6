"""Partial pooling of the step-length constant over phone models (``pocketnav venue build``).

A survey holds walks of several phones (and walkers). Weinberg's ``K`` of each phone is the ratio
estimate ``sum L / sum W`` over its walks' level segments (landmark length ``L``, Weinberg sum
``W``, :func:`pocketnav.imu.handheld.fit_weinberg_k`); one constant for every phone biases each
by their spread, one per phone carries each phone's sampling noise. The random-effects estimate
between the two (DerSimonian and Laird 1986; Gelman et al., *Bayesian Data Analysis*, 5.5) takes
each phone's constant towards the venue's by the share of its sampling variance in its total
variance: a phone with many consistent walks keeps its own, a phone with few noisy walks, or a
survey whose phones agree, the venue's. So the choice is the data's, made on the survey alone,
with no leave-route-out score involved.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def ratio_variance(lengths_m: FloatArray, weinberg_sums: FloatArray) -> float:
    """The sampling variance of the ratio estimate ``sum L / sum W`` of ``n >= 2`` walks (per
    walk ``L`` and ``W``; Cochran, *Sampling Techniques*, 6.3): ``n / (n - 1)`` times the
    ``W``-weighted mean square of the walks' ratios about it, over ``n``. NaN for fewer than two
    walks or no steps."""
    length = np.asarray(lengths_m, dtype=float)
    wsum = np.asarray(weinberg_sums, dtype=float)
    n, total = len(wsum), float(np.sum(wsum))
    if n < 2 or not total > 0:
        return float("nan")
    k = float(np.sum(length)) / total
    resid = length - k * wsum  # W_i (L_i / W_i - k)
    return float(n / (n - 1) * np.sum(resid ** 2) / total ** 2)


def between_variance(estimates: Sequence[float], variances: Sequence[float]) -> float:
    """DerSimonian and Laird's moment estimate of the variance between groups (here phone
    models) of per-group ``estimates`` with sampling ``variances``: ``max(0, (Q - (m - 1)) /
    (S1 - S2 / S1))`` with ``Q`` the inverse-variance weighted sum of squares about the weighted
    mean, ``S1``, ``S2`` the sums of the weights and their squares; 0 for fewer than two
    groups."""
    est = np.asarray(estimates, dtype=float)
    w = 1.0 / np.asarray(variances, dtype=float)
    if len(est) < 2:
        return 0.0
    mean = float(np.sum(w * est) / np.sum(w))
    q = float(np.sum(w * (est - mean) ** 2))
    s1, s2 = float(np.sum(w)), float(np.sum(w ** 2))
    return max(0.0, (q - (len(est) - 1)) / (s1 - s2 / s1))


def shrink(estimate: float, variance: float, target: float, tau2: float) -> tuple[float, float]:
    """``estimate`` pulled towards ``target``: ``target + b (estimate - target)`` with ``b =
    tau2 / (tau2 + variance)`` (the group's own share); returns the pooled value and ``b``."""
    b = tau2 / (tau2 + variance) if tau2 + variance > 0 else 0.0
    return target + b * (estimate - target), b


__all__ = ["between_variance", "ratio_variance", "shrink"]
