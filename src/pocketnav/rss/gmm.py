"""The paper's Gaussian-mixture ranging: one GMM per case over (RSS..., distance feature).

Model (Correa et al. 2016, Sec. 2.3). For each case (A: phone + watch, B: phone only, C: watch
only) the observation vector ``x = (r, f)`` stacks the RSS values ``r`` (dBm; 2 of them in Case A,
1 in B and C) and a distance feature ``f`` (``f = log10(d / 1 m)`` by default, or ``f = d`` in m)::

    p(x) = sum_k pi_k N(x | mu_k, Sigma_k)

fitted by expectation-maximisation (scikit-learn ``GaussianMixture``, full covariances) on a
calibration walk with known distances. The number of components is configured or chosen by the
Bayesian information criterion over ``1..max_components``.

Distance given the RSS. Partition each component as ``mu_k = (mu_r, mu_f)``, ``Sigma_k =
[[S_rr, S_rf], [S_fr, S_ff]]``. Then ``N(r, f | mu_k, Sigma_k) = N(r | mu_r, S_rr) N(f | m_k(r), s_k^2)``
with the Gaussian conditioning formulas::

    m_k(r) = mu_f + S_fr S_rr^-1 (r - mu_r),     s_k^2 = S_ff - S_fr S_rr^-1 S_rf

so, with the RSS fixed, ``ln p(r, f) = ln p(r) + ln sum_k w_k(r) N(f | m_k(r), s_k^2)`` where
``w_k(r) = pi_k N(r | mu_r, S_rr) / p(r)`` are the components' posterior weights; each term is
quadratic in ``f``.

- ``method="map"`` (the paper): ``f_hat = argmax_f ln p(r, f)``. The mixture in ``f`` is 1-D: we
  evaluate it on every component's conditional mean and on a grid of ``grid_size`` points spanning
  ``[min_k (m_k - 3 s_k), max_k (m_k + 3 s_k)]`` (vectorised over measurements), start from the
  best grid point and from every component's conditional mean, refine each by the Gaussian-mixture mean-shift fixed point
  ``f <- sum_k g_k(f) m_k / s_k^2 / sum_k g_k(f) / s_k^2`` (``g_k`` the responsibilities at ``f``),
  which increases the density monotonically and converges to the mode (Carreira-Perpinan 2000,
  IEEE TPAMI 22(11)), then polish with a few safeguarded Newton steps (kept only where they
  increase the density) and keep the best; tested against a brute-force dense grid. The argmax is taken in the model's
  own variable ``f`` (for ``log10d``, ``d_hat = 10 ** f_hat``).
- ``method="mean"``: the conditional mean ``E[d | r]``.

Either way the returned uncertainty is the conditional standard deviation of ``d`` given ``r``,
from the mixture moments: for ``f = log10 d`` each component is log-normal in ``d`` with
``E[d] = exp(L m + L^2 s^2 / 2)``, ``E[d^2] = exp(2 L m + 2 L^2 s^2)``, ``L = ln 10``; for ``f = d``
``E[d] = m``, ``E[d^2] = m^2 + s^2``; then ``Var = sum w_k E_k[d^2] - (sum w_k E_k[d])^2``.

The default feature is ``log10d``: it is the variable in which the path-loss model is linear and
the noise homoscedastic, and it won on held-out data (blocked cross-validation of the predictive
density of the distance, :func:`select_feature`; numbers in ``docs/rss.md``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from threadpoolctl import threadpool_limits

from pocketnav.errors import ConfigError, InputError
from pocketnav.rss._estimator import FittedModel
from pocketnav.rss._gmm_map import _map_kernel

if TYPE_CHECKING:  # scikit-learn is imported where a mixture is fitted or restored, so that
    from sklearn.mixture import GaussianMixture  # ranging with a loaded model does not load it


def logsumexp(a: NDArray[np.float64], axis: int) -> NDArray[np.float64]:
    """``ln sum exp(a)`` along ``axis``, the largest term taken out first (a row of ``-inf`` gives
    ``-inf``; one term gives that term exactly). ``scipy.special.logsumexp`` computes the same to
    4 ulp (``tests/rss/test_gmm.py``); importing it cost 0.06 s of every ``track`` (0.11 s on its
    own: ``scipy.special``'s array-API layer; docs/first_run.md), more than all the ranging."""
    m = np.max(a, axis=axis, keepdims=True)
    m = np.where(np.isfinite(m), m, 0.0)
    with np.errstate(divide="ignore"):
        out = np.log(np.sum(np.exp(a - m), axis=axis, keepdims=True)) + m
    return np.squeeze(out, axis=axis)

FEATURES = ("log10d", "d")
LN10 = float(np.log(10.0))
_LOG2PI = float(np.log(2.0 * np.pi))


@dataclass(eq=False, repr=False)
class GmmRanging(FittedModel):
    """GMM over (RSS..., distance feature) and the distance estimate given RSS.

    Parameters
    ----------
    n_components : int or None
        Number of mixture components; None chooses it by BIC over ``1..max_components``.
    max_components : int
        Upper bound of the BIC search.
    feature : {"log10d", "d"}
        Distance feature modelled jointly with the RSS.
    reg_covar : float
        Added to the covariance diagonals by EM (scikit-learn's regulariser; units^2 of the
        features: dB^2 and feature^2). Default 1e-4.
    n_init, max_iter, tol : int, int, float
        Passed to :class:`sklearn.mixture.GaussianMixture`.
    random_state : int or None
        Seed of the k-means initialisation (fits are reproducible for an int).
    min_distance_m : float
        Estimated distances are clipped to at least this, m.
    grid_size : int
        Grid points of the MAP search (see module docstring).
    refine_iter : int
        Mean-shift refinement iterations after the grid search.
    bic_max_samples : int
        The BIC search over the number of components uses at most this many rows (an evenly
        strided subsample, deterministic); the chosen number is then fitted on all rows.

    Attributes
    ----------
    n_rss_ : int
        Number of RSS columns (2 for Case A, 1 otherwise).
    n_components_ : int
        Components of the fitted mixture.
    weights_, means_, covariances_ : arrays (K,), (K, D), (K, D, D)
        Mixture parameters, D = n_rss_ + 1 (the last coordinate is the distance feature).
    gmm_ : sklearn.mixture.GaussianMixture
        The fitted (or restored) mixture.
    bic_ : dict of int -> float
        BIC of each number of components tried.
    converged_ : bool
        Whether EM converged.
    n_ : int
        Number of training observations.
    """

    WHAT = "GMM model"

    n_components: int | None = None
    max_components: int = 6
    feature: str = "log10d"
    reg_covar: float = 1e-4
    n_init: int = 1
    max_iter: int = 200
    tol: float = 1e-3
    random_state: int | None = 0
    min_distance_m: float = 0.5
    grid_size: int = 48
    refine_iter: int = 40
    bic_max_samples: int = 10000

    def __repr__(self) -> str:
        extra = f", n_components_={self.n_components_}, n_={self.n_}" if self.is_fitted else ""
        return f"GmmRanging(feature={self.feature!r}{extra})"

    @property
    def is_fitted(self) -> bool:
        return hasattr(self, "weights_")

    @property
    def gmm_(self) -> GaussianMixture:
        """The fitted mixture as a scikit-learn ``GaussianMixture`` (restored on first use for a
        model read from a file)."""
        if getattr(self, "_gmm", None) is None:
            self._check_fitted()
            self._gmm = _restore_sklearn(self.weights_, self.means_, self.covariances_)
        return self._gmm

    @gmm_.setter
    def gmm_(self, value: GaussianMixture) -> None:
        self._gmm = value

    def _check_params(self) -> None:
        if self.feature not in FEATURES:
            raise ConfigError(f"GmmRanging.feature must be one of {FEATURES}, got {self.feature!r}")
        if self.n_components is not None and not (isinstance(self.n_components, int | np.integer)
                                                  and self.n_components >= 1):
            raise ConfigError(f"GmmRanging.n_components must be an int >= 1 or None, got "
                              f"{self.n_components!r}")
        if not (isinstance(self.max_components, int | np.integer) and self.max_components >= 1):
            raise ConfigError(f"GmmRanging.max_components must be an int >= 1, got {self.max_components!r}")
        if not self.min_distance_m > 0:
            raise ConfigError(f"GmmRanging.min_distance_m must be > 0, got {self.min_distance_m!r}")
        if not (isinstance(self.grid_size, int | np.integer) and self.grid_size >= 2):
            raise ConfigError(f"GmmRanging.grid_size must be an int >= 2, got {self.grid_size!r}")

    # --------------------------------------------------------------------------- features
    def to_feature(self, d_m: ArrayLike) -> NDArray[np.float64]:
        """Distance (m) to the model's feature."""
        d = np.asarray(d_m, dtype=float)
        if self.feature == "log10d":
            return np.log10(np.maximum(d, self.min_distance_m))
        return d

    def from_feature(self, f: ArrayLike) -> NDArray[np.float64]:
        """Feature back to distance (m), clipped to ``min_distance_m``."""
        f = np.asarray(f, dtype=float)
        d = 10.0**f if self.feature == "log10d" else f
        return np.maximum(d, self.min_distance_m)

    def _check_rss(self, rss_dbm: ArrayLike, n_rss: int | None = None) -> NDArray[np.float64]:
        r = np.asarray(rss_dbm, dtype=float)
        if r.ndim == 1:
            r = r[:, None]
        want = self.n_rss_ if n_rss is None else n_rss
        if r.ndim != 2 or r.shape[1] != want:
            raise InputError(f"GmmRanging: expected rss_dbm of shape (n, {want}), got {np.shape(rss_dbm)}")
        if not np.all(np.isfinite(r)):
            raise InputError("GmmRanging: rss_dbm contains NaN or inf")
        return r

    # -------------------------------------------------------------------------------- fit
    def fit(self, rss_dbm: ArrayLike, d_m: ArrayLike) -> GmmRanging:
        """Fit the mixture by EM on ``(rss..., feature(d))``.

        scikit-learn's ``fit(X, y)`` order, as :meth:`pocketnav.rss.PathLossModel.fit`: the
        measurements (RSS) first, the targets (distances) second.

        Parameters
        ----------
        rss_dbm : (n, c) or (n,) float
            RSS per receiver, dBm (c = 2 for Case A: phone, watch).
        d_m : (n,) float
            True distance of each observation, m.

        Returns
        -------
        self

        Warns
        -----
        sklearn.exceptions.ConvergenceWarning
            When EM did not converge within ``max_iter`` (naming the number of components).
        """
        from sklearn.exceptions import ConvergenceWarning

        self._check_params()
        r = np.asarray(rss_dbm, dtype=float)
        r = r[:, None] if r.ndim == 1 else r
        if r.ndim != 2:
            raise InputError(f"GmmRanging.fit: rss_dbm must be (n, c), got shape {r.shape}")
        r = self._check_rss(r, r.shape[1])
        d = np.asarray(d_m, dtype=float).ravel()
        if d.size != r.shape[0]:
            raise InputError(f"GmmRanging.fit: {r.shape[0]} RSS rows but {d.size} distances")
        if not np.all(np.isfinite(d)) or np.any(d < 0):
            raise InputError("GmmRanging.fit: d_m must be finite and >= 0")
        x = np.column_stack([r, self.to_feature(d)])
        dim = x.shape[1]
        n_par1 = dim + dim * (dim + 1) / 2  # parameters per component
        ks = ([int(self.n_components)] if self.n_components is not None
              else list(range(1, int(self.max_components) + 1)))
        if x.shape[0] < 2 * n_par1 * ks[0]:
            raise InputError(f"GmmRanging.fit: {x.shape[0]} observations are too few for {ks[0]} "
                             f"{dim}-D Gaussian component(s) (need at least {int(2 * n_par1 * ks[0])})")
        # BIC search: only numbers of components with >= 2 observations per free parameter
        ks = [k for k in ks if k == ks[0] or x.shape[0] >= 2 * k * n_par1]
        bic: dict[int, float] = {}
        xs = x
        if len(ks) > 1 and x.shape[0] > self.bic_max_samples:
            xs = x[:: int(np.ceil(x.shape[0] / self.bic_max_samples))]
        fits = {}
        for k in ks:
            fits[k] = self._em(k, xs)
            bic[k] = float(fits[k].bic(xs))
        k = min(bic, key=bic.__getitem__)
        g = fits[k] if xs is x else self._em(k, x)
        if not g.converged_:
            warnings.warn(f"GmmRanging: EM did not converge for {k} components in {self.max_iter} "
                          "iterations; raise max_iter or tol", ConvergenceWarning, stacklevel=2)
        self.n_rss_ = r.shape[1]
        self.bic_ = bic
        self.converged_ = bool(g.converged_)
        self.n_ = int(x.shape[0])
        self._set_params_arrays(g.weights_, g.means_, g.covariances_)
        self.gmm_ = g
        return self

    def _em(self, k: int, x: NDArray[np.float64]) -> GaussianMixture:
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.mixture import GaussianMixture

        g = GaussianMixture(n_components=k, covariance_type="full", reg_covar=self.reg_covar,
                            n_init=self.n_init, max_iter=self.max_iter, tol=self.tol,
                            random_state=self.random_state)
        # EM on 2-3 features works on tiny matrices: BLAS threads only add overhead (and on a
        # loaded machine, contention that made fits 10x slower), so run them single-threaded.
        with warnings.catch_warnings(), threadpool_limits(limits=1):
            warnings.simplefilter("ignore", ConvergenceWarning)
            g.fit(x)
        return g

    def _set_params_arrays(self, weights: ArrayLike, means: ArrayLike, covs: ArrayLike) -> None:
        w = np.array(weights, dtype=float)
        mu = np.array(means, dtype=float)
        cov = np.array(covs, dtype=float)
        k, dim = mu.shape
        self.n_components_ = int(k)
        self.weights_, self.means_, self.covariances_ = w, mu, cov
        c = dim - 1
        # Conditioning of the distance feature on the RSS, per component (module docstring).
        s_rr = cov[:, :c, :c]
        s_rf = cov[:, :c, c]
        chol = np.linalg.cholesky(s_rr)
        self._a = np.linalg.solve(s_rr, s_rf[:, :, None])[:, :, 0]  # (K, c) = S_rr^-1 S_rf
        self._s2 = cov[:, c, c] - np.einsum("kc,kc->k", s_rf, self._a)
        if np.any(self._s2 <= 0):
            raise InputError("GmmRanging: a component has a non-positive conditional variance")
        self._chol_rr = chol
        self._logdet_rr = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        self._logw = np.log(w)

    # -------------------------------------------------------------------------- evaluation
    def conditional(self, rss_dbm: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64],
                                                        NDArray[np.float64], NDArray[np.float64]]:
        """Per-component conditional of the feature given the RSS.

        Returns
        -------
        log_w : (n, K)
            ``ln(pi_k N(r | mu_r, S_rr))`` (unnormalised posterior log weights; their
            logsumexp is ``ln p(r)``).
        m : (n, K)
            Conditional means ``m_k(r)`` of the feature.
        s2 : (K,)
            Conditional variances ``s_k^2`` (do not depend on r).
        log_pr : (n,)
            ``ln p(r)``.
        """
        self._check_fitted()
        r = self._check_rss(rss_dbm)
        c = self.n_rss_
        dr = r[:, None, :] - self.means_[None, :, :c]  # (n, K, c)
        m = self.means_[None, :, c] + np.einsum("nkc,kc->nk", dr, self._a)
        # Mahalanobis via triangular solves, per component (K is small)
        maha = np.empty(m.shape)
        for k in range(self.n_components_):
            z = np.linalg.solve(self._chol_rr[k], dr[:, k, :].T)  # (c, n)
            maha[:, k] = np.sum(z * z, axis=0)
        log_w = self._logw[None, :] - 0.5 * (c * _LOG2PI + self._logdet_rr[None, :] + maha)
        return log_w, m, self._s2.copy(), logsumexp(log_w, axis=1)

    def log_likelihood(self, rss_dbm: ArrayLike, d_m: ArrayLike) -> NDArray[np.float64]:
        """Joint log density ``ln p(r, f(d))`` of each row (in the feature's units), (n,)."""
        log_w, m, s2, _ = self.conditional(rss_dbm)
        f = self.to_feature(np.asarray(d_m, dtype=float).ravel())
        return self._loglik_f(log_w, m, s2, f[:, None])[:, 0]

    def conditional_logpdf(self, rss_dbm: ArrayLike, d_m: ArrayLike) -> NDArray[np.float64]:
        """``ln p(d | r)``: predictive log density of the distance (per metre) given the RSS, (n,).

        For ``feature="log10d"`` the Jacobian ``1 / (d ln 10)`` is included, so both features are
        scored in the same variable (this is the held-out criterion of :func:`select_feature`).
        """
        log_w, m, s2, log_pr = self.conditional(rss_dbm)
        d = np.maximum(np.asarray(d_m, dtype=float).ravel(), self.min_distance_m)
        f = self.to_feature(d)
        ll = self._loglik_f(log_w, m, s2, f[:, None])[:, 0] - log_pr
        if self.feature == "log10d":
            ll = ll - np.log(d * LN10)
        return ll

    @staticmethod
    def _loglik_f(log_w: NDArray, m: NDArray, s2: NDArray, f: NDArray) -> NDArray:
        """``ln sum_k exp(log_w_k) N(f | m_k, s2_k)`` for f of shape (n, G) -> (n, G)."""
        z = f[:, :, None] - m[:, None, :]  # (n, G, K)
        t = log_w[:, None, :] - 0.5 * (_LOG2PI + np.log(s2) + z * z / s2)
        return logsumexp(t, axis=2)

    def _f_bounds(self) -> float:
        return float(np.log10(self.min_distance_m)) if self.feature == "log10d" else self.min_distance_m

    def map_feature(self, rss_dbm: ArrayLike) -> NDArray[np.float64]:
        """``argmax_f ln p(r, f)`` per row (see module docstring), feature units, (n,)."""
        log_w, m, s2, _ = self.conditional(rss_dbm)
        return _map_kernel(np.ascontiguousarray(log_w), np.ascontiguousarray(m),
                           np.ascontiguousarray(s2), float(self._f_bounds()), int(self.grid_size),
                           int(self.refine_iter))

    def conditional_moments(self, rss_dbm: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Conditional mean and standard deviation of ``d`` (m) given the RSS, (n,), (n,)."""
        log_w, m, s2, log_pr = self.conditional(rss_dbm)
        w = np.exp(log_w - log_pr[:, None])
        if self.feature == "log10d":
            e1 = np.exp(LN10 * m + 0.5 * LN10**2 * s2)
            e2 = np.exp(2 * LN10 * m + 2 * LN10**2 * s2)
        else:
            e1 = m
            e2 = m * m + s2
        mean = np.sum(w * e1, axis=1)
        var = np.maximum(np.sum(w * e2, axis=1) - mean**2, 0.0)
        return mean, np.sqrt(var)

    def distance(self, rss_dbm: ArrayLike, method: str = "map") -> tuple[NDArray[np.float64],
                                                                        NDArray[np.float64]]:
        """Distance estimate and its standard deviation given the RSS.

        Parameters
        ----------
        rss_dbm : (n, c) float
            RSS per receiver, dBm.
        method : {"map", "mean"}
            ``map``: the paper's argmax of the joint log-likelihood; ``mean``: ``E[d | r]``.

        Returns
        -------
        d_m : (n,) float
            Estimated distance, m (>= ``min_distance_m``).
        sigma_d_m : (n,) float
            Conditional standard deviation of ``d`` given ``r``, m.
        """
        if method not in ("map", "mean"):
            raise ConfigError(f"GmmRanging.distance: method must be 'map' or 'mean', got {method!r}")
        mean, sd = self.conditional_moments(rss_dbm)
        if method == "mean":
            return np.maximum(mean, self.min_distance_m), sd
        return self.from_feature(self.map_feature(rss_dbm)), sd

    # ----------------------------------------------------------------------------- persistence
    def _fitted_dict(self) -> dict[str, Any]:
        """The mixture arrays (explicit lists) and fit statistics."""
        return {
            "n_rss": self.n_rss_,
            "weights": self.weights_.tolist(),
            "means": self.means_.tolist(),
            "covariances": self.covariances_.tolist(),
            "bic": {str(k): v for k, v in self.bic_.items()},
            "converged": self.converged_,
            "n": self.n_,
        }

    def _restore_fitted(self, d: dict[str, Any]) -> None:
        w = np.asarray(d["weights"], dtype=float)
        mu = np.asarray(d["means"], dtype=float)
        cov = np.asarray(d["covariances"], dtype=float)
        n_rss = int(d["n_rss"])
        k = w.size
        if mu.shape != (k, n_rss + 1) or cov.shape != (k, n_rss + 1, n_rss + 1):
            raise InputError(f"GMM arrays have inconsistent shapes: weights {w.shape}, means "
                             f"{mu.shape}, covariances {cov.shape} for {n_rss} RSS columns")
        if not (np.all(np.isfinite(w)) and np.all(w > 0) and abs(w.sum() - 1) < 1e-6):
            raise InputError("GMM weights must be positive and sum to 1")
        if not np.allclose(cov, np.swapaxes(cov, 1, 2)):
            raise InputError("GMM covariances must be symmetric")
        try:
            np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            raise InputError("GMM covariances must be positive definite") from None
        self.n_rss_ = n_rss
        self.bic_ = {int(kk): float(v) for kk, v in d.get("bic", {}).items()}
        self.converged_ = bool(d["converged"])
        self.n_ = int(d["n"])
        self._set_params_arrays(w, mu, cov)


def _restore_sklearn(w: NDArray, mu: NDArray, cov: NDArray) -> GaussianMixture:
    """A fitted-looking GaussianMixture with exactly these parameters (for score_samples etc.)."""
    from scipy.linalg import solve_triangular
    from sklearn.mixture import GaussianMixture

    k, dim = mu.shape
    gm = GaussianMixture(n_components=k, covariance_type="full")
    gm.weights_ = w.copy()
    gm.means_ = mu.copy()
    gm.covariances_ = cov.copy()
    prec_chol = np.empty_like(cov)
    for i in range(k):
        c = np.linalg.cholesky(cov[i])
        prec_chol[i] = solve_triangular(c, np.eye(dim), lower=True).T
    gm.precisions_cholesky_ = prec_chol
    gm.precisions_ = np.einsum("kij,klj->kil", prec_chol, prec_chol)
    gm.converged_ = True
    gm.n_iter_ = 0
    gm.lower_bound_ = -np.inf
    gm.n_features_in_ = dim
    return gm


def select_feature(
    rss_dbm: ArrayLike,
    d_m: ArrayLike,
    fold: ArrayLike,
    method: str = "map",
    **params: Any,
) -> tuple[str, dict[str, dict[str, float]]]:
    """Choose the distance feature by blocked cross-validation.

    For each fold value ``j`` a :class:`GmmRanging` per feature is fitted on the rows with
    ``fold != j`` and scored on the rows with ``fold == j``. The criterion is the mean held-out
    negative log predictive density of the true distance, ``-ln p(d | r)`` (per metre, so both
    features are scored in the same variable): a proper scoring rule that rewards both the
    estimate and its stated uncertainty, which WLS uses as its weight. The mean absolute
    distance error of the ``method`` estimate is reported too. Ties go to ``log10d``.

    Parameters
    ----------
    rss_dbm : (n, c) float
    d_m : (n,) float
    fold : (n,) int
        Fold of each row; use contiguous blocks of time, not random rows (successive RSS are
        correlated).
    method : {"map", "mean"}
    **params
        Other GmmRanging parameters.

    Returns
    -------
    best : str
    scores : dict feature -> {"nll", "mae_m", "rmse_m", "median_m", "n", "folds"}
    """
    r = np.asarray(rss_dbm, dtype=float)
    r = r[:, None] if r.ndim == 1 else r
    d = np.asarray(d_m, dtype=float)
    fo = np.asarray(fold)
    folds = np.unique(fo)
    if folds.size < 2:
        raise InputError("select_feature: need at least two folds")
    scores: dict[str, dict[str, float]] = {}
    for feat in FEATURES:
        nll, err = [], []
        for j in folds:
            te = fo == j
            g = GmmRanging(feature=feat, **params).fit(r[~te], d[~te])
            nll.append(-g.conditional_logpdf(r[te], d[te]))
            err.append(np.abs(g.distance(r[te], method=method)[0] - d[te]))
        e = np.concatenate(err)
        scores[feat] = {"nll": float(np.concatenate(nll).mean()), "mae_m": float(e.mean()),
                        "rmse_m": float(np.sqrt(np.mean(e**2))), "median_m": float(np.median(e)),
                        "n": int(e.size), "folds": int(folds.size)}
    best = min(FEATURES, key=lambda f: (scores[f]["nll"], f != "log10d"))
    return best, scores
