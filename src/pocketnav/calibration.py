"""Calibration: fit the path-loss models and the per-case GMMs from walks with known positions.

For each measurement the receiver position comes from the session's exact truth when present
(simulated sessions), otherwise from the landmark reference path (constant speed between
consecutive landmark presses, the paper's ground truth; measurements outside the first..last press
are not used). The distance of a measurement is ``|p(t) - a|`` with ``a`` the anchor position and
``t`` the observation time (for Case A the mean of the phone's and the watch's times).

What is fitted (see :class:`CalibrationConfig` for the values):

- one :class:`~pocketnav.rss.PathLossModel` per device on all of that device's per-epoch
  measurements (merged per epoch exactly as at run time, :mod:`pocketnav.rss.pairing`);
- optionally one per (device, anchor) for anchors with at least ``per_anchor_min_count``
  measurements spanning at least ``per_anchor_min_log10_span`` decades of distance (a factor of 2
  by default: less than that cannot pin the exponent); other anchors use the device model;
- one :class:`~pocketnav.rss.GmmRanging` per case A, B, C on the phone + watch pairing and one
  (``"phone"``) on every phone measurement (the phone-only ablation), each with at least
  ``gmm_min_count`` observations; the distance feature per case is chosen by blocked
  cross-validation when ``feature="auto"`` (contiguous blocks of ``holdout_block_s`` seconds in
  ``holdout_every`` folds; criterion the held-out predictive density of the distance, pooled
  over the cases so that one feature serves all), and the scores are recorded in ``fit_stats``;
- the step model via :func:`pocketnav.imu.fit_step_model` when the sessions have IMU + landmarks.

The receiver positions come from :func:`pocketnav.reference.best_positions`. The filters' noise
values are tuned separately (:func:`pocketnav.tuning.tune_fusion`); the two together are
:func:`pocketnav.pipeline.calibrate_and_tune`.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pocketnav.epochs import EPOCH_S, n_epochs
from pocketnav.errors import ConfigError, InputError, PocketnavError
from pocketnav.imu import fit_step_model
from pocketnav.model import PositioningModel
from pocketnav.reference import best_positions
from pocketnav.rss.gmm import FEATURES, GmmRanging, select_feature
from pocketnav.rss.models import RssModels
from pocketnav.rss.pairing import (
    CASE_A,
    CASE_B,
    CASE_C,
    CASES,
    DEFAULT_WINDOW_S,
    Observations,
    pair_observations,
)
from pocketnav.rss.pathloss import PathLossModel
from pocketnav.session import Session


@dataclass(frozen=True)
class CalibrationConfig:
    """Calibration settings (documented defaults).

    Attributes
    ----------
    window_s : float
        Quasi-simultaneous pairing window, s (see :mod:`pocketnav.rss.pairing`).
    epoch_s : float
        Epoch length, s.
    min_distance_m : float
        Distances are clipped to at least this in the models, m.
    per_anchor : bool
        Also fit per-anchor path-loss models (default False: the paper's single model per device).
    per_anchor_min_count : int
        Minimum measurements of one anchor by one device for its own model.
    per_anchor_min_log10_span : float
        Minimum spread ``log10(d_max / d_min)`` of those measurements.
    gmm_components : int or None
        Components per GMM. None (default): BIC over ``1..gmm_max_components`` for a case with at
        least ``gmm_bic_min_count`` observations, one component below that (see ``docs/rss.md``:
        on a few-minute calibration walk the extra components BIC adds model the shape of the RSS
        marginal, sensitivity cut and quantisation, not the distance given the RSS, and WLS
        positions got worse on every replica path and seed we tried).
    gmm_max_components : int
    gmm_bic_min_count : int
        Observations needed for the BIC search (0: always search).
    gmm_min_count : int
        A case with fewer observations gets no GMM (noted in ``fit_stats``).
    feature : {"auto", "log10d", "d"}
        GMM distance feature; ``auto`` picks one for all cases by blocked cross-validation of the
        predictive density of the distance (:func:`pocketnav.rss.select_feature`, pooled).
    gmm_method : {"map", "mean"}
        Estimator used to score the feature selection (and recorded for run time).
    holdout_block_s : float
        Block length of the cross-validation folds, s.
    holdout_every : int
        Number of folds: block ``b`` belongs to fold ``b % holdout_every``.
    random_state : int
        Seed of the EM initialisation.
    fit_step_model : bool
        Fit the step model when the sessions allow it.
    """

    window_s: float = DEFAULT_WINDOW_S
    epoch_s: float = EPOCH_S
    min_distance_m: float = 0.5
    per_anchor: bool = False
    per_anchor_min_count: int = 60
    per_anchor_min_log10_span: float = 0.3
    gmm_components: int | None = None
    gmm_max_components: int = 6
    gmm_bic_min_count: int = 2000
    gmm_min_count: int = 40
    feature: str = "auto"
    gmm_method: str = "map"
    holdout_block_s: float = 30.0
    holdout_every: int = 4
    random_state: int = 0
    fit_step_model: bool = True

    def __post_init__(self) -> None:
        if self.feature not in ("auto", *FEATURES):
            raise ConfigError(f"CalibrationConfig.feature must be 'auto', 'log10d' or 'd', got {self.feature!r}")
        if self.gmm_method not in ("map", "mean"):
            raise ConfigError(f"CalibrationConfig.gmm_method must be 'map' or 'mean', got {self.gmm_method!r}")
        if not self.window_s >= 0:
            raise ConfigError(f"CalibrationConfig.window_s must be >= 0, got {self.window_s!r}")
        if not self.epoch_s > 0:
            raise ConfigError(f"CalibrationConfig.epoch_s must be > 0, got {self.epoch_s!r}")
        if int(self.holdout_every) < 2:
            raise ConfigError("CalibrationConfig.holdout_every must be >= 2")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass
class LabelledObservations:
    """Observations of one session with their true distances (rows without a position removed)."""

    obs: Observations
    d_m: NDArray[np.float64]
    anchor_id: NDArray[np.str_]
    block: NDArray[np.int64]
    source: str


def labelled_observations(
    session: Session,
    devices: tuple[str, ...],
    window_s: float = DEFAULT_WINDOW_S,
    epoch_s: float = EPOCH_S,
    holdout_block_s: float = 30.0,
) -> LabelledObservations:
    """Pair a session's measurements and attach the true distance of each observation."""
    if session.anchors is None or len(session.anchors) == 0:
        raise InputError("session has no anchors table (anchors.csv)", session.path)
    t0 = session.t_start_s
    n = n_epochs(t0, session.t_end_s, epoch_s)
    obs = pair_observations(session.wifi, session.anchors, t0, n, window_s, epoch_s, devices)
    xy, source = best_positions(session, obs.t_s, "calibration")
    ok = np.isfinite(xy[:, 0])
    obs = obs.select(ok)
    xy = xy[ok]
    a_xy = session.anchors.xy_m[obs.anchor]
    d = np.hypot(*(xy - a_xy).T)
    block = np.floor((obs.t_s - t0) / holdout_block_s).astype(np.int64)
    return LabelledObservations(obs, d, session.anchors.anchor_id[obs.anchor], block, source)


def _rss_rows(obs: Observations, key: str) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Rows and RSS matrix of the GMM ``key`` (``A``/``B``/``C`` or ``phone`` / ``watch``)."""
    if key == "A":
        m = obs.case == CASE_A
        return m, np.column_stack([obs.rss_phone_dbm[m], obs.rss_watch_dbm[m]])
    if key == "B":
        m = obs.case == CASE_B
        return m, obs.rss_phone_dbm[m][:, None]
    if key == "C":
        m = obs.case == CASE_C
        return m, obs.rss_watch_dbm[m][:, None]
    col = obs.rss_phone_dbm if key == "phone" else obs.rss_watch_dbm
    m = np.isfinite(col)
    return m, col[m][:, None]


def _ranging_stats(est: NDArray[np.float64], d: NDArray[np.float64]) -> dict[str, float]:
    e = np.abs(est - d)
    return {"n": int(e.size), "mae_m": float(e.mean()), "rmse_m": float(np.sqrt(np.mean(e**2))),
            "median_m": float(np.median(e)), "p90_m": float(np.quantile(e, 0.9))}


def calibrate(sessions: list[Session], config: CalibrationConfig | None = None) -> PositioningModel:
    """Fit a :class:`~pocketnav.model.PositioningModel` from sessions with known positions.

    Parameters
    ----------
    sessions : list of Session
        Each with anchors, WiFi, and truth or >= 2 landmark presses.
    config : CalibrationConfig, optional

    Returns
    -------
    PositioningModel
    """
    cfg = CalibrationConfig() if config is None else config
    if not sessions:
        raise InputError("calibrate: no sessions given")
    notes: list[str] = []
    inputs: list[dict[str, Any]] = []
    pooled: dict[str, list[LabelledObservations]] = {"single": [], "pair": []}
    block_offset = 0
    for s in sessions:
        parts = {}
        for kind, devs in (("phone", ("phone",)), ("watch", ("watch",)), ("pair", ("phone", "watch"))):
            lo = labelled_observations(s, devs, cfg.window_s, cfg.epoch_s, cfg.holdout_block_s)
            lo.block = lo.block + block_offset
            parts[kind] = lo
            pooled["pair" if kind == "pair" else "single"].append(lo)
        block_offset = int(max(p.block.max(initial=block_offset) for p in parts.values())) + 1
        inputs.append({"name": s.name, "path": None if s.path is None else str(s.path),
                       "positions": parts["pair"].source,
                       "observations": parts["pair"].obs.counts()})
    # "single": each device paired alone (phone rows are case B, watch rows case C), i.e. every
    # per-epoch measurement of that device, as the phone-only methods see them at run time.
    single = _concat(pooled["single"])
    pair = _concat(pooled["pair"])
    stats: dict[str, Any] = {"observations": pair.obs.counts(), "notes": notes}

    pathloss: dict[str, PathLossModel] = {}
    per_anchor: dict[str, dict[str, PathLossModel]] = {}
    stats["pathloss"] = {}
    for dev in ("phone", "watch"):
        m, r = _rss_rows(single.obs, dev)
        if m.sum() < 3:
            notes.append(f"no path-loss model for {dev}: {int(m.sum())} measurements")
            continue
        pl = PathLossModel(min_distance_m=cfg.min_distance_m).fit(r[:, 0], single.d_m[m])
        pathloss[dev] = pl
        est, _ = pl.distance(r[:, 0])
        stats["pathloss"][dev] = {"p0_dbm": pl.p0_dbm_, "alpha": pl.alpha_, "sigma_db": pl.sigma_db_,
                                  "n": pl.n_, "ranging": _ranging_stats(est, single.d_m[m])}
        if cfg.per_anchor:
            per_anchor[dev] = {}
            ids = single.anchor_id[m]
            for aid in np.unique(ids):
                sel = ids == aid
                dd = single.d_m[m][sel]
                span = np.log10(np.maximum(dd.max(), cfg.min_distance_m) /
                                np.maximum(dd.min(), cfg.min_distance_m))
                if sel.sum() < cfg.per_anchor_min_count or span < cfg.per_anchor_min_log10_span:
                    continue
                try:
                    per_anchor[dev][str(aid)] = PathLossModel(min_distance_m=cfg.min_distance_m).fit(
                        r[sel, 0], dd)
                except InputError as exc:
                    notes.append(f"{dev} anchor {aid}: no own path-loss model ({exc})")
            stats["pathloss"][dev]["per_anchor"] = sorted(per_anchor[dev])

    gmms: dict[str, GmmRanging] = {}
    stats["gmm"] = {}
    todo: dict[str, tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], dict]] = {}
    for key in ("A", "B", "C", "phone"):
        src = single if key == "phone" else pair
        m, r = _rss_rows(src.obs, key)
        n_key = int(m.sum())
        if n_key < cfg.gmm_min_count:
            notes.append(f"no GMM for {key}: {n_key} observations (< {cfg.gmm_min_count})")
            continue
        k = cfg.gmm_components
        if k is None and n_key < cfg.gmm_bic_min_count:
            k = 1
        params: dict[str, Any] = dict(n_components=k, max_components=cfg.gmm_max_components,
                                      random_state=cfg.random_state,
                                      min_distance_m=cfg.min_distance_m)
        todo[key] = (r, src.d_m[m], src.block[m] % cfg.holdout_every, params)
        stats["gmm"][key] = {"components_by": "config" if cfg.gmm_components is not None
                             else ("bic" if k is None else f"n < {cfg.gmm_bic_min_count}")}
    feature = cfg.feature
    if feature == "auto":
        # one feature for every case, by the observation-weighted mean held-out score over the
        # cases (per-case choices on a few hundred observations flip on noise)
        scores: dict[str, Any] = {}
        for key, (r, d, fold, params) in todo.items():
            if key == "B" and not np.isfinite(pair.obs.rss_watch_dbm).any():
                continue  # identical to "phone" without watch data
            counts = np.bincount(fold, minlength=cfg.holdout_every)
            if counts.min() >= 5 and r.shape[0] - counts.max() >= cfg.gmm_min_count:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    _, scores[key] = select_feature(r, d, fold, method=cfg.gmm_method, **params)
        if scores:
            tot = {f: sum(sc[f]["nll"] * sc[f]["n"] for sc in scores.values()) /
                   sum(sc[f]["n"] for sc in scores.values()) for f in FEATURES}
            feature = min(FEATURES, key=lambda f: (tot[f], f != "log10d"))
            stats["feature_selection"] = {
                "chosen": feature, "pooled_nll": tot, "per_case": scores,
                "criterion": "blocked cross-validation: held-out -ln p(d | rss), observation-"
                             "weighted mean over the cases"}
        else:
            feature = "log10d"
            stats["feature_selection"] = {"chosen": feature, "pooled_nll": None, "per_case": {},
                                          "criterion": "too little data for cross-validation"}
    no_watch = not np.isfinite(pair.obs.rss_watch_dbm).any()
    for key, (r, d, _, params) in todo.items():
        if key == "B" and no_watch and "phone" in todo:
            # without any watch data case B is every phone observation: the "phone" model
            continue
        g = GmmRanging(feature=feature, **params).fit(r, d)
        gmms[key] = g
        est, _ = g.distance(r, method=cfg.gmm_method)
        stats["gmm"][key].update({"feature": feature, "n_components": g.n_components_,
                                  "bic": g.bic_, "converged": g.converged_, "n": g.n_,
                                  "ranging_in_sample": _ranging_stats(est, d)})
    if "phone" in gmms and "B" in todo and "B" not in gmms:
        gmms["B"] = gmms["phone"]
        stats["gmm"]["B"] = dict(stats["gmm"]["phone"], same_as="phone")

    step_model = None
    if cfg.fit_step_model:
        usable = [s for s in sessions if s.imu is not None and s.landmarks is not None
                  and len(s.landmarks) >= 2]
        if len(usable) == len(sessions):
            try:
                step_model = fit_step_model(usable)
            except PocketnavError as exc:
                notes.append(f"step model not fitted: {exc}")
        else:
            notes.append("step model not fitted: not every session has an IMU log and landmarks")
        if step_model is not None:
            stats["step_model"] = step_model.to_dict()

    rss = RssModels(pathloss=pathloss, pathloss_per_anchor=per_anchor, gmm=gmms,
                    window_s=cfg.window_s, epoch_s=cfg.epoch_s)
    return PositioningModel(rss=rss, step_model=step_model, config=cfg.to_dict(), inputs=inputs,
                            fit_stats=stats)


def _concat(parts: list[LabelledObservations]) -> LabelledObservations:
    names = Observations.__dataclass_fields__
    obs = Observations(*(np.concatenate([getattr(p.obs, f) for p in parts]) for f in names))
    return LabelledObservations(obs, np.concatenate([p.d_m for p in parts]),
                                np.concatenate([p.anchor_id for p in parts]),
                                np.concatenate([p.block for p in parts]),
                                ",".join(sorted({p.source for p in parts})))


__all__ = ["CalibrationConfig", "calibrate", "labelled_observations", "CASES"]
