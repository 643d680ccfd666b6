"""Record-level driver: a session + a positioning model -> WLS fixes on the 1 s epoch grid.

Methods (the paper's names, Correa et al. 2016 Sec. 4):

- ``"wls-phone"``: phone WiFi only, ranges from the phone's log-distance path-loss model (the
  anchor's own model when calibration fitted one), sigma by the delta method;
- ``"wls-smart"``: phone + watch, observations paired into cases A/B/C, ranges from the per-case
  GMM (the paper's contribution), sigma = conditional std of ``d`` given the RSS;
- ``"wls-phone-gmm"``: phone only with the GMM fitted on every phone measurement (ablation:
  what the GMM alone brings without the watch);
- ``"wls-smart-pl"``: phone + watch without pairing and without the GMM, each receiver's
  measurement ranged by its own path-loss model (ablation: what the second receiver's extra
  measurements bring without the GMM; beyond the paper, the ranges of ``ekf-smart-pl-tc``).

Each epoch's ranges go to :func:`pocketnav.rss.wls.wls_csr` (weights ``1 / sigma^2``). Epochs with
fewer than ``min_anchors`` distinct anchors are NaN rows; the trajectory's ``extra`` holds
``n_anchors`` (distinct anchors heard, float), ``degenerate`` (0/1) and ``converged`` (0/1).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.epochs import epoch_times, n_epochs
from pocketnav.errors import ConfigError, InputError
from pocketnav.records import Anchors, Trajectory
from pocketnav.rss.models import RssModels
from pocketnav.rss.pairing import CASE_A, CASE_B, CASE_C, CASES, Observations, pair_observations
from pocketnav.rss.wls import DEFAULT_MIN_ANCHORS, WlsResult, wls_csr
from pocketnav.session import Session

METHODS: dict[str, tuple[tuple[str, ...], str]] = {
    "wls-phone": (("phone",), "pathloss"),
    "wls-smart": (("phone", "watch"), "gmm"),
    "wls-phone-gmm": (("phone",), "gmm"),
    "wls-smart-pl": (("phone", "watch"), "pathloss"),
}
"""method -> (devices, ranging)."""


@dataclass(frozen=True)
class WlsConfig:
    """Run-time settings of the WLS fixes (see :mod:`pocketnav.rss.wls` for their meaning).

    Attributes
    ----------
    min_anchors : int
        Distinct anchors needed for a fix (default 3).
    gmm_method : {"map", "mean"}
        GMM distance estimator (default the paper's ``map``).
    cov_scale : {"model", "residual"}
        Fix covariance scaling (default ``model``: ``(J^T W J)^-1``).
    min_spread_m, min_spread_ratio, min_geometry_ratio : float
        Degeneracy thresholds.
    max_iter : int
    tol_m : float
    """

    min_anchors: int = DEFAULT_MIN_ANCHORS
    gmm_method: str = "map"
    cov_scale: str = "model"
    min_spread_m: float = 0.5
    min_spread_ratio: float = 0.05
    min_geometry_ratio: float = 1e-3
    max_iter: int = 50
    tol_m: float = 1e-7

    def __post_init__(self) -> None:
        if self.gmm_method not in ("map", "mean"):
            raise ConfigError(f"WlsConfig.gmm_method must be 'map' or 'mean', got {self.gmm_method!r}")
        if self.cov_scale not in ("model", "residual"):
            raise ConfigError(f"WlsConfig.cov_scale must be 'model' or 'residual', got {self.cov_scale!r}")
        if int(self.min_anchors) < 3:
            raise ConfigError(f"WlsConfig.min_anchors must be >= 3, got {self.min_anchors!r}")


def estimate_ranges(
    obs: Observations,
    anchors: Anchors,
    rss: RssModels,
    ranging: str,
    phone_only: bool = False,
    gmm_method: str = "map",
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Distance and its standard deviation for each observation, m.

    Parameters
    ----------
    obs : Observations
    anchors : Anchors
        The table ``obs.anchor`` indexes.
    rss : RssModels
    ranging : {"pathloss", "gmm"}
    phone_only : bool
        Case-B rows use the ``"phone"`` GMM (all phone measurements) instead of case B's.
    gmm_method : {"map", "mean"}

    Returns
    -------
    d_m, sigma_d_m : (M,) float
        NaN where no model covers the row (e.g. case A rows under path-loss ranging, or a case
        without a GMM); such rows are dropped by the caller with a warning.
    """
    d = np.full(len(obs), np.nan)
    s = np.full(len(obs), np.nan)
    if ranging == "pathloss":
        for case, dev, col in ((CASE_B, "phone", obs.rss_phone_dbm), (CASE_C, "watch", obs.rss_watch_dbm)):
            rows = np.flatnonzero(obs.case == case)
            if rows.size == 0:
                continue
            ids = anchors.anchor_id[obs.anchor[rows]]
            per = rss.pathloss_per_anchor.get(dev, {})
            own = np.isin(ids, list(per)) if per else np.zeros(rows.size, bool)
            if (~own).any():
                pl = rss.pathloss_for(dev, "")
                d[rows[~own]], s[rows[~own]] = pl.distance(col[rows[~own]])
            for aid in np.unique(ids[own]):
                r = rows[ids == aid]
                d[r], s[r] = per[str(aid)].distance(col[r])
        return d, s
    if ranging != "gmm":
        raise ConfigError(f"ranging must be 'pathloss' or 'gmm', got {ranging!r}")
    for case in (CASE_A, CASE_B, CASE_C):
        rows = np.flatnonzero(obs.case == case)
        if rows.size == 0:
            continue
        key = "phone" if (phone_only and case == CASE_B) else CASES[case]
        g = rss.gmm.get(key)
        if g is None:
            continue
        if case == CASE_A:
            r = np.column_stack([obs.rss_phone_dbm[rows], obs.rss_watch_dbm[rows]])
        elif case == CASE_B:
            r = obs.rss_phone_dbm[rows][:, None]
        else:
            r = obs.rss_watch_dbm[rows][:, None]
        d[rows], s[rows] = g.distance(r, method=gmm_method)
    return d, s


@dataclass(frozen=True, eq=False)
class RangedObservations:
    """The observations of a WLS method on a session with their ranges (before any WLS solve).

    Attributes
    ----------
    t_s : (n,) float
        Epoch times of the session's grid.
    obs : Observations
        Paired observations that have a ranging model (rows without one dropped and counted).
    d_m, sigma_m : (M,) float
        Range and its standard deviation per row of ``obs``.
    summary : dict
        ``method``, ``observations`` (counts per case before the drop) and, when rows were dropped,
        ``observations_without_model``.
    """

    t_s: NDArray[np.float64]
    obs: Observations
    d_m: NDArray[np.float64]
    sigma_m: NDArray[np.float64]
    summary: dict[str, Any]


def ranged_observations(
    session: Session, model: Any, method: str, config: WlsConfig | None = None
) -> RangedObservations:
    """Pair the method's devices' measurements and range them (see the module docstring); the
    shared first half of :func:`wls_result` and of the tightly-coupled filter's
    :func:`pocketnav.fusion.ekf_tc.epoch_ranges`, so a caller that needs both computes it once."""
    cfg = WlsConfig() if config is None else config
    if method not in METHODS:
        raise ConfigError(f"unknown WLS method {method!r} (expected one of {sorted(METHODS)})")
    if session.anchors is None or len(session.anchors) == 0:
        raise InputError("session has no anchors table (anchors.csv): no WLS fixes", session.path)
    devices, ranging = METHODS[method]
    rss = model.rss
    t0 = session.t_start_s
    n = n_epochs(t0, session.t_end_s, rss.epoch_s)
    t = epoch_times(t0, n, rss.epoch_s)
    obs = pair_observations(session.wifi, session.anchors, t0, n, rss.window_s, rss.epoch_s, devices,
                            pair=ranging == "gmm")
    d, s = estimate_ranges(obs, session.anchors, rss, ranging, phone_only=(devices == ("phone",)),
                           gmm_method=cfg.gmm_method)
    ok = np.isfinite(d) & np.isfinite(s) & (s > 0)
    summary: dict[str, Any] = {"method": method, "observations": obs.counts()}
    if not ok.all():
        dropped = obs.select(~ok).counts()
        summary["observations_without_model"] = dropped
        warnings.warn(f"{method}: {int((~ok).sum())} observations have no ranging model in the "
                      f"positioning model and were dropped (per case: {dropped})", stacklevel=4)
    return RangedObservations(t, obs.select(ok), d[ok], s[ok], summary)


def wls_result(
    session: Session, model: Any, method: str, config: WlsConfig | None = None,
    ranged: RangedObservations | None = None,
) -> tuple[NDArray[np.float64], WlsResult, Observations, dict[str, Any]]:
    """Epoch times, the kernel's result, the observations used and a summary (see :func:`wls_fixes`).

    ``ranged``: the session's :func:`ranged_observations` for this method, when already computed."""
    cfg = WlsConfig() if config is None else config
    r = ranged_observations(session, model, method, cfg) if ranged is None else ranged
    if session.anchors is None:
        raise InputError("session has no anchors table (anchors.csv): no WLS fixes", session.path)
    n = len(r.t_s)
    obs_ok = r.obs
    offsets = np.searchsorted(obs_ok.epoch, np.arange(n + 1)).astype(np.int64)
    res = wls_csr(offsets, obs_ok.anchor, session.anchors.xy_m[obs_ok.anchor], r.d_m, r.sigma_m,
                  min_anchors=cfg.min_anchors, max_iter=cfg.max_iter, tol_m=cfg.tol_m,
                  min_spread_m=cfg.min_spread_m, min_spread_ratio=cfg.min_spread_ratio,
                  min_geometry_ratio=cfg.min_geometry_ratio, cov_scale=cfg.cov_scale)
    summary = dict(r.summary)
    summary.update(res.summary())
    summary["too_few_anchors"] = int(np.sum(res.n_anchors < cfg.min_anchors))
    return r.t_s, res, obs_ok, summary


def wls_fixes(
    session: Session, model: Any, method: str, config: WlsConfig | None = None,
    ranged: RangedObservations | None = None,
) -> Trajectory:
    """WLS fixes of ``session`` on its 1 s epoch grid.

    Parameters
    ----------
    session : Session
        With anchors and WiFi (devices as the method needs).
    model : PositioningModel
        From :func:`pocketnav.calibration.calibrate` / :func:`pocketnav.model.load_model` (a
        :class:`pocketnav.model.PositioningModel`; only its ``rss`` section is used).
    method : {"wls-phone", "wls-smart", "wls-phone-gmm"}
    config : WlsConfig, optional
    ranged : RangedObservations, optional
        The session's :func:`ranged_observations` for ``method``, when already computed.

    Returns
    -------
    Trajectory
        ``method`` = the given name; NaN rows where there is no fix; ``cov_m2`` (NaN without a
        fix); ``extra`` = ``n_anchors`` (float), ``degenerate`` (0/1), ``converged`` (0/1).
    """
    t, res, _, _ = wls_result(session, model, method, config, ranged)
    return Trajectory(t, res.xy_m[:, 0], res.xy_m[:, 1], method, cov_m2=res.cov_m2,
                      extra={"n_anchors": res.n_anchors.astype(float),
                             "degenerate": res.degenerate.astype(float),
                             "converged": res.converged.astype(float)})
