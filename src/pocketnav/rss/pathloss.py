"""Log-distance path-loss model: fit from (RSS, distance) pairs and invert RSS to a distance.

Model (the classic single-receiver model, Correa et al. 2016, Sec. 2.2; Rappaport, *Wireless
Communications*, Sec. 4.9)::

    P = P0 - 10 * alpha * log10(d / d0) + X,     X ~ N(0, sigma^2),     d0 = 1 m

with ``P`` the received power (dBm), ``P0`` the power at the reference distance ``d0``, ``alpha``
the path-loss exponent and ``sigma`` the shadowing / fading standard deviation (dB).

Fit
    Ordinary least squares of ``P`` on ``u = log10(max(d, min_distance_m) / d0)`` (the model is
    linear in ``u``). Distances below ``min_distance_m`` (default 0.5 m) are clipped to it before the
    logarithm: at ``d -> 0`` the log diverges and the model does not hold in the near field anyway.
    ``sigma`` is the residual standard deviation with ``n - p`` degrees of freedom (``p`` = 2
    parameters, 1 if ``alpha`` is fixed). With ``alpha`` fixed (``fixed_alpha``) only ``P0`` is
    fitted (useful for per-anchor offsets with little data).

Inversion
    Given ``P``, ``log10(d / d0) ~ N((P0 - P) / (10 alpha), s10^2)`` with ``s10 = sigma / (10 alpha)``;
    so ``d`` is log-normal. :meth:`PathLossModel.distance` returns the maximum-likelihood estimate
    ``d_hat = d0 * 10 ** ((P0 - P) / (10 alpha))`` (the log-normal's median) and the first-order
    (delta-method) standard deviation ``sigma_d = d_hat * ln(10) * s10``, which grows in proportion
    to the distance: near anchors are trusted more, as the paper's WLS weights require.
    :meth:`PathLossModel.distance_interval` gives the exact log-normal interval.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import ConfigError, InputError
from pocketnav.rss._estimator import FittedModel

LN10 = float(np.log(10.0))


@dataclass(eq=False, repr=False)
class PathLossModel(FittedModel):
    """Log-distance path-loss model (scikit-learn estimator conventions).

    Parameters
    ----------
    d0_m : float
        Reference distance, m (default 1 m, the paper's convention).
    min_distance_m : float
        Distances below this are clipped to it, both when fitting and in :meth:`distance` (the
        near field is outside the model), m. Default 0.5 m.
    max_distance_m : float or None
        Inverted distances are clipped to at most this, m (None: no upper clip).
    fixed_alpha : float or None
        If set, the exponent is fixed to this value and only ``P0`` (and ``sigma``) are fitted.
    min_sigma_db : float
        Lower bound of the fitted ``sigma`` (guards against a degenerate zero-residual fit), dB.

    Attributes
    ----------
    p0_dbm_ : float
        Fitted power at ``d0_m``, dBm.
    alpha_ : float
        Fitted path-loss exponent (dimensionless, > 0).
    sigma_db_ : float
        Residual standard deviation, dB.
    n_ : int
        Number of (distance, RSS) pairs used.
    """

    WHAT = "path-loss model"

    d0_m: float = 1.0
    min_distance_m: float = 0.5
    max_distance_m: float | None = None
    fixed_alpha: float | None = None
    min_sigma_db: float = 0.5

    def __repr__(self) -> str:
        fitted = ""
        if self.is_fitted:
            fitted = (f", p0_dbm_={self.p0_dbm_:.2f}, alpha_={self.alpha_:.3f}, "
                      f"sigma_db_={self.sigma_db_:.2f}, n_={self.n_}")
        return f"PathLossModel(d0_m={self.d0_m}, min_distance_m={self.min_distance_m}{fitted})"

    @property
    def is_fitted(self) -> bool:
        return hasattr(self, "alpha_")

    def _check_params(self) -> None:
        if not (np.isfinite(self.d0_m) and self.d0_m > 0):
            raise ConfigError(f"PathLossModel.d0_m must be > 0, got {self.d0_m!r}")
        if not (np.isfinite(self.min_distance_m) and self.min_distance_m > 0):
            raise ConfigError(f"PathLossModel.min_distance_m must be > 0, got {self.min_distance_m!r}")
        if self.max_distance_m is not None and not self.max_distance_m > self.min_distance_m:
            raise ConfigError("PathLossModel.max_distance_m must exceed min_distance_m, got "
                              f"{self.max_distance_m!r}")
        if self.fixed_alpha is not None and not (np.isfinite(self.fixed_alpha) and self.fixed_alpha > 0):
            raise ConfigError(f"PathLossModel.fixed_alpha must be > 0, got {self.fixed_alpha!r}")
        if not self.min_sigma_db >= 0:
            raise ConfigError(f"PathLossModel.min_sigma_db must be >= 0, got {self.min_sigma_db!r}")

    def _u(self, d_m: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.log10(np.maximum(d_m, self.min_distance_m) / self.d0_m)

    # ------------------------------------------------------------------------------------ fit
    def fit(self, rss_dbm: ArrayLike, d_m: ArrayLike) -> PathLossModel:
        """Fit ``P0``, ``alpha`` and ``sigma`` by least squares in ``log10 d``.

        scikit-learn's ``fit(X, y)`` order, as :meth:`pocketnav.rss.GmmRanging.fit`: the
        measurements (RSS) first, the targets (distances) second.

        Parameters
        ----------
        rss_dbm : (n,) float
            Received signal strength, dBm.
        d_m : (n,) float
            Distance between receiver and anchor, m (>= 0).

        Returns
        -------
        self

        Raises
        ------
        InputError
            Mismatched / non-finite inputs, too few points, no spread of distances, or a fitted
            exponent that is not positive (RSS does not fall with distance in these data).
        """
        self._check_params()
        d = np.asarray(d_m, dtype=float).ravel()
        p = np.asarray(rss_dbm, dtype=float).ravel()
        if d.shape != p.shape:
            raise InputError(f"PathLossModel.fit: rss_dbm has {p.size} values, d_m {d.size}")
        if not (np.all(np.isfinite(d)) and np.all(np.isfinite(p))):
            raise InputError("PathLossModel.fit: rss_dbm / d_m contain NaN or inf")
        if np.any(d < 0):
            raise InputError("PathLossModel.fit: negative distance in d_m")
        n_par = 1 if self.fixed_alpha is not None else 2
        if d.size < n_par + 1:
            raise InputError(f"PathLossModel.fit: need at least {n_par + 1} points, got {d.size}")
        u = self._u(d)
        if self.fixed_alpha is not None:
            alpha = float(self.fixed_alpha)
            p0 = float(np.mean(p + 10.0 * alpha * u))
        else:
            if np.ptp(u) < 1e-6:
                raise InputError("PathLossModel.fit: all distances are equal (after clipping): "
                                 "alpha cannot be fitted (set fixed_alpha)")
            slope, p0 = np.polyfit(u, p, 1)
            alpha = float(-slope / 10.0)
            p0 = float(p0)
            if not alpha > 0:
                raise InputError(f"PathLossModel.fit: fitted alpha={alpha:.3g} <= 0 (RSS does not "
                                 "decrease with distance in these data)")
        resid = p - (p0 - 10.0 * alpha * u)
        sigma = float(np.sqrt(np.sum(resid**2) / (d.size - n_par)))
        self.p0_dbm_ = p0
        self.alpha_ = alpha
        self.sigma_db_ = max(sigma, float(self.min_sigma_db))
        self.n_ = int(d.size)
        return self

    # ----------------------------------------------------------------------------- evaluation
    def predict_rss(self, d_m: ArrayLike) -> NDArray[np.float64]:
        """Mean RSS at distance ``d_m`` (same shape), dBm."""
        self._check_fitted()
        d = np.asarray(d_m, dtype=float)
        return self.p0_dbm_ - 10.0 * self.alpha_ * self._u(d)

    def log_likelihood(self, rss_dbm: ArrayLike, d_m: ArrayLike) -> NDArray[np.float64]:
        """``ln N(rss | P(d), sigma^2)`` elementwise (broadcast), nats; the measurements first, as
        :meth:`fit` and :meth:`pocketnav.rss.GmmRanging.log_likelihood` take them."""
        self._check_fitted()
        mu = self.predict_rss(d_m)
        from scipy import stats  # imported on use: loading it costs ~0.5 s per command

        return stats.norm.logpdf(np.asarray(rss_dbm, dtype=float), mu, self.sigma_db_)

    def log10_distance(self, rss_dbm: ArrayLike) -> tuple[NDArray[np.float64], float]:
        """Mean and std of ``log10(d / d0)`` given the RSS (unclipped)."""
        self._check_fitted()
        p = np.asarray(rss_dbm, dtype=float)
        return (self.p0_dbm_ - p) / (10.0 * self.alpha_), self.sigma_db_ / (10.0 * self.alpha_)

    def distance(self, rss_dbm: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Invert RSS to distance with its uncertainty.

        Parameters
        ----------
        rss_dbm : array of float
            RSS, dBm (any shape).

        Returns
        -------
        d_m : array, same shape
            Maximum-likelihood distance ``d0 * 10**((P0 - P) / (10 alpha))`` clipped to
            ``[min_distance_m, max_distance_m]``, m.
        sigma_d_m : array, same shape
            Delta-method standard deviation ``d_m * ln(10) * sigma / (10 alpha)``, m.
        """
        mu10, s10 = self.log10_distance(rss_dbm)
        d = self.d0_m * 10.0**mu10
        hi = np.inf if self.max_distance_m is None else self.max_distance_m
        d = np.clip(d, self.min_distance_m, hi)
        return d, d * LN10 * s10

    def distance_interval(
        self, rss_dbm: ArrayLike, level: float = 0.9
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Central ``level`` interval of the log-normal distance given the RSS, m (lower, upper)."""
        if not 0 < level < 1:
            raise ConfigError(f"level must be in (0, 1), got {level!r}")
        mu10, s10 = self.log10_distance(rss_dbm)
        from scipy import stats

        z = stats.norm.ppf(0.5 + level / 2.0)
        return self.d0_m * 10.0 ** (mu10 - z * s10), self.d0_m * 10.0 ** (mu10 + z * s10)

    # ---------------------------------------------------------------------------- persistence
    def _fitted_dict(self) -> dict[str, Any]:
        return {"p0_dbm": self.p0_dbm_, "alpha": self.alpha_, "sigma_db": self.sigma_db_, "n": self.n_}

    def _restore_fitted(self, d: dict[str, Any]) -> None:
        self.p0_dbm_ = float(d["p0_dbm"])
        self.alpha_ = float(d["alpha"])
        self.sigma_db_ = float(d["sigma_db"])
        self.n_ = int(d["n"])
        if not (np.isfinite(self.alpha_) and self.alpha_ > 0 and np.isfinite(self.p0_dbm_)
                and np.isfinite(self.sigma_db_) and self.sigma_db_ > 0):
            raise InputError("path-loss model: alpha and sigma_db must be finite and > 0")
