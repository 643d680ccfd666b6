"""Beyond the paper: a tightly-coupled EKF (methods ``ekf-phone-tc``, ``ekf-smart-tc``,
``ekf-smart-pl-tc``).

The paper's EKF (:mod:`pocketnav.fusion.ekf`) is *loosely* coupled: each epoch's ranges are first
turned into a WLS fix, which exists only when at least three distinct anchors were heard, and the
fix enters the filter as a position measurement. Here the filter takes the individual ranges
themselves, so an epoch with one or two anchors still corrects the position (along the directions
to those anchors), and one bad range costs one scalar update, not a whole fix.

Model
-----
State ``s = [x_m, y_m, v_mps, psi_rad, b_rad]`` and prediction exactly as the heading-bias EKF
(:mod:`pocketnav.fusion.ekf_hb`; the same compiled kernel
:func:`pocketnav.fusion._kernels.predict`)::

    x+ = x + T v cos(psi),   y+ = y + T v sin(psi),   v+ = v,   psi+ = psi,   b+ = b
    P+ = F P F^T + Q T,      Q = diag(q_xy, q_xy, q_v, q_psi, q_bias)   (per second)

Measurements of one epoch, processed in this order:

1. PDR speed and heading, ``z = [v_pdr, psi_pdr]`` with ``psi_pdr = psi + b`` (the heading-bias
   EKF's rows, :func:`pocketnav.fusion.ekf_hb._update_hb`), ``R = diag(r_v, r_psi)``;
2. each range ``d_i`` to an anchor ``a_i`` heard in the epoch, one scalar EKF update each
   (sequential processing; the state and ``H_i`` are re-linearised after every range)::

       h_i(s) = |p - a_i|,    H_i = [(p - a_i) / max(|p - a_i|, rho_min), 0, 0, 0]   (1 x 5)
       R_i = (k sigma_i)^2 + r0

   where ``p = (x, y)``, ``sigma_i`` is the ranging model's std of that observation (GMM
   conditional std for ``wls-smart`` ranging, delta-method path-loss std for ``wls-phone``), ``k``
   (``range_k``) and ``r0`` (``range_r0_m2``) are configuration, and ``rho_min``
   (``min_dist_m``) keeps ``H_i`` finite when the estimate sits on an anchor.

   - Gate: with the innovation ``y_i = d_i - h_i(s)`` and ``S_i = H_i P H_i^T + R_i``, range ``i``
     is rejected when ``y_i^2 / S_i > gate_chi2`` (a 1-dof chi-square threshold; 0 disables the
     gate). Rejected ranges are counted per epoch.
   - Robust option (``huber_c > 0``): a range whose normalised innovation ``|nu_i| = |y_i| /
     sqrt(S_i)`` exceeds ``huber_c`` is kept with ``R_i`` inflated by ``|nu_i| / huber_c`` (the
     Huber weight ``huber_c / |nu_i|`` of an IRLS step), so it pulls less than a clean range.
   - Order (``order``): ``"nearest"`` processes the epoch's ranges by increasing measured ``d_i``
     (short ranges are the accurate ones, so later, longer ranges are linearised at a better
     position); ``"given"`` keeps the observation order.

Each scalar update is the Joseph form of :func:`pocketnav.fusion._covariance.joseph_correct`, the state
heading and bias wrapped to (-pi, pi] after it.

Option: per-anchor range biases (``range_bias_sigma_m > 0``; off by default)
-------------------------------------------------------------------------------
A standard remedy for correlated NLOS / shadowing range errors, modelled as first-order
Gauss-Markov error states as in tightly-coupled GNSS / INS integration (e.g. Groves, *Principles of
GNSS, Inertial, and Multisensor Integrated Navigation Systems*, 2nd ed., 2013): the state is augmented
with one bias ``beta_j`` per row ``j`` of the session's anchor table, ``s = [x, y, v, psi, b,
beta_0 .. beta_N-1]``, each a first-order Gauss-Markov process::

    beta_j+ = phi beta_j,   phi = exp(-T / tau),   Q_bb = sigma_beta^2 (1 - phi^2) I
    F = diag(F_5, phi I)   (the first five states predicted exactly as above)
    h_i(s) = |p - a_i| + beta_anchor(i),   H_i = [(p - a_i) / max(|p - a_i|, rho_min), 0, 0, 0,
                                                  e_anchor(i)]

with ``sigma_beta = range_bias_sigma_m`` (stationary std; each bias starts at 0 with variance
``sigma_beta^2``) and ``tau = range_bias_tau_s``. Gate and Huber use the augmented ``S_i``. The
PDR rows are then two sequential scalar updates (``R`` is diagonal, so this equals the joint
update), and every scalar update uses the Joseph form expanded for one sparse row (O(n^2)). The
5-state code path is untouched when the option is off. On the replica the option did not help
(``docs/fusion_tc.md``, "Per-anchor range-bias states"), so it stays off and is not in
:data:`pocketnav.tuning.TC_GRID`. The epoch's
NIS is the sum of the scalar NIS of every measurement used, with ``dof`` = the number of rows used
(2 + ranges used); under a consistent model it is ``chi2(dof)``.

Streaming :class:`TcEkf` (``predict(dt_s)``, ``update(v_mps, heading_rad, anchor_xy_m, d_m,
sigma_m, anchor=None)``, or separately ``update_pdr`` / ``update_ranges``) and batch
:func:`run_ekf_tc` run the same compiled kernels, bit for bit. :func:`pocketnav.rss.ranges.epoch_ranges` builds the per-epoch ranges
of a session from the RSS code, :func:`tc_track` makes the method's
:class:`~pocketnav.records.Trajectory` and :func:`pocketnav.tuning.tune_fusion` tunes the
configuration (:class:`pocketnav.fusion.config.TcEkfConfig`) on a calibration walk. Results and the
tuning are documented in ``docs/fusion_tc.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import InputError
from pocketnav.frames import wrap_angle
from pocketnav.fusion import _kernels as K
from pocketnav.fusion.config import TcEkfConfig
from pocketnav.fusion.ekf import StreamingFilter, batch
from pocketnav.records import Trajectory

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


# ------------------------------------------------------------------------------ input checks


def _checked_ranges(where: str, anchor_xy_m: ArrayLike | None, d_m: ArrayLike | None,
                    sigma_m: ArrayLike | None) -> tuple[FloatArray, FloatArray, FloatArray]:
    if anchor_xy_m is None and d_m is None and sigma_m is None:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0)
    if anchor_xy_m is None or d_m is None or sigma_m is None:
        raise InputError(f"{where}: anchor_xy_m, d_m and sigma_m go together")
    a = np.ascontiguousarray(np.asarray(anchor_xy_m, dtype=float).reshape(-1, 2)) \
        if np.size(anchor_xy_m) else np.zeros((0, 2))
    d = np.ascontiguousarray(np.asarray(d_m, dtype=float).reshape(-1))
    s = np.ascontiguousarray(np.asarray(sigma_m, dtype=float).reshape(-1))
    if a.shape != (len(d), 2) or s.shape != d.shape:
        raise InputError(f"{where}: expected anchor_xy_m (M, 2), d_m (M,), sigma_m (M,), got "
                         f"{np.shape(anchor_xy_m)}, {np.shape(d_m)}, {np.shape(sigma_m)}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(d)) and np.all(d >= 0)
            and np.all(np.isfinite(s)) and np.all(s > 0)):
        raise InputError(f"{where}: anchor positions must be finite, ranges finite and >= 0 m, "
                         "sigmas finite and > 0 m")
    return a, d, s


def _checked_x0(where: str, x0: ArrayLike, n_bias: int = 0) -> FloatArray:
    x = np.array(x0, dtype=float, copy=True).reshape(-1)
    if x.shape == (4,):
        x = np.r_[x, 0.0]
    if x.shape == (5,) and n_bias:
        x = np.r_[x, np.zeros(n_bias)]
    if x.shape != (5 + n_bias,) or not np.all(np.isfinite(x)):
        extra = f" or {5 + n_bias} (with the range biases, m)" if n_bias else ""
        raise InputError(f"{where}: expected 4 or 5{extra} finite numbers [x_m, y_m, v_mps, "
                         f"heading_rad(, bias_rad)], got {x0!r}")
    x[3] = wrap_angle(x[3])
    x[4] = wrap_angle(x[4])
    return x


def _checked_anchor(where: str, anchor: ArrayLike | None, m: int, n_anchors: int) -> IntArray:
    """Anchor-table rows of ``m`` ranges, each in ``[0, n_anchors)`` (``None``: all 0 when
    ``m == 0``, else an error)."""
    if anchor is None:
        if m:
            raise InputError(f"{where}: the range-bias states need each range's anchor index "
                             "(anchor=...)")
        return np.zeros(0, dtype=np.int64)
    a = np.asarray(anchor).reshape(-1)
    if a.size and not np.issubdtype(a.dtype, np.integer):
        raise InputError(f"{where}: anchor indices must be integers, got {a.dtype}")
    a = np.ascontiguousarray(a, dtype=np.int64)
    if a.shape != (m,):
        raise InputError(f"{where}: expected {m} anchor indices (one per range), got {a.shape}")
    if m and (a.min() < 0 or a.max() >= n_anchors):
        raise InputError(f"{where}: anchor indices must be in [0, {n_anchors}) (the anchor table), "
                         f"got {a.min()}..{a.max()}")
    return a


# ------------------------------------------------------------------------------ streaming filter


class TcEkf(StreamingFilter):
    """Streaming tightly-coupled EKF (see the module docstring for the model).

    Parameters
    ----------
    x0 : (4,), (5,) or (5 + n_anchors,) array_like
        ``[x_m, y_m, v_mps, heading_rad]`` (bias 0) or with the bias ``b_rad`` appended (and,
        with the range-bias states, the ``n_anchors`` range biases in m; default 0).
    config : TcEkfConfig, optional
    n_anchors : int, optional
        Size of the anchor table; needed when ``config.range_bias_sigma_m > 0`` (one range-bias
        state per anchor), ignored otherwise.

    Attributes
    ----------
    x : (5,) or (5 + n_anchors,) ndarray
        State ``[x_m, y_m, v_mps, heading_rad, heading_bias_rad(, range_bias_m ...)]``.
    P : (5, 5) or (5 + n_anchors, 5 + n_anchors) ndarray
        Covariance.
    n_bias : int
        Number of range-bias states (0 when the option is off).
    nis : float
        NIS of the last :meth:`update` (sum over its rows; nan when no row was used).
    dof : int
        Rows used by the last update.
    n_used, n_gated : int
        Ranges applied / rejected by the gate in the last update.
    """

    def __init__(self, x0: ArrayLike, config: TcEkfConfig | None = None,
                 n_anchors: int | None = None) -> None:
        self.config = TcEkfConfig() if config is None else config
        c = self.config
        if c.range_bias and (n_anchors is None or int(n_anchors) < 1):
            raise InputError("TcEkf: range_bias_sigma_m > 0 needs n_anchors >= 1 (the size of the "
                             f"anchor table), got {n_anchors!r}")
        self.n_bias = int(n_anchors) if c.range_bias and n_anchors is not None else 0
        self.x = _checked_x0("TcEkf.x0", x0, self.n_bias)
        self.P = np.diag(np.r_[c.p0_diag, np.full(self.n_bias, c.range_bias_sigma_m ** 2)])
        self._q = c.q_per_s
        self._r4 = c.r_pdr
        self.nis, self.dof, self.n_used, self.n_gated = np.nan, 0, 0, 0

    def _propagate(self, dt_s: float) -> None:
        """The prediction of :meth:`StreamingFilter.predict`: with the range-bias states, the
        decaying bias block too."""
        if self.n_bias:
            c = self.config
            K.predict_bias_step(self.x, self.P, dt_s, self._q, 1.0 / float(c.range_bias_tau_s),
                               float(c.range_bias_sigma_m) ** 2)
        else:
            K.predict(self.x, self.P, dt_s, self._q)

    def _pdr(self, v_mps: float, heading_rad: float) -> tuple[float, int]:
        """The PDR rows' kernel (with the range-bias states, two scalar updates)."""
        if self.n_bias:
            c = self.config
            e, dof = K.update_pdr_bias(self.x, self.P, v_mps, heading_rad, float(c.r_v_m2ps2),
                                       float(c.r_psi_rad2))
        else:
            e, dof = K.update_pdr(self.x, self.P, v_mps, heading_rad, self._r4)
        return float(e), int(dof)

    def _ranges(self, a: FloatArray, d: FloatArray, s: FloatArray,
                ai: IntArray | None) -> tuple[float, int, int, NDArray[np.bool_]]:
        """The ranges' kernel; ``ai``: the checked anchor rows (with the range-bias states)."""
        c = self.config
        used = np.zeros(len(d), dtype=np.bool_)
        if ai is not None:
            e, nu, ng = K.update_ranges_bias(self.x, self.P, a, ai, d, s, float(c.range_k),
                                             float(c.range_r0_m2), float(c.gate_chi2),
                                             float(c.huber_c), c.order == "nearest",
                                             float(c.min_dist_m), used)
        else:
            e, nu, ng = K.update_ranges(self.x, self.P, a, d, s, float(c.range_k),
                                        float(c.range_r0_m2), float(c.gate_chi2),
                                        float(c.huber_c), c.order == "nearest",
                                        float(c.min_dist_m), used)
        return float(e), int(nu), int(ng), used

    def _anchor(self, where: str, anchor: ArrayLike | None, m: int) -> IntArray | None:
        """The checked anchor rows of ``m`` ranges with the range-bias states, else ``None``."""
        return _checked_anchor(where, anchor, m, self.n_bias) if self.n_bias else None

    def update(self, v_mps: float = np.nan, heading_rad: float = np.nan,
               anchor_xy_m: ArrayLike | None = None, d_m: ArrayLike | None = None,
               sigma_m: ArrayLike | None = None, anchor: ArrayLike | None = None) -> float:
        """One epoch's correction: PDR speed / heading (NaN = absent), then the ranges.

        Parameters
        ----------
        v_mps, heading_rad : float
            PDR speed (m/s) and PDR heading (rad, measures ``psi + b``); NaN = not measured.
        anchor_xy_m : (M, 2) array_like, optional
            Position of the anchor of each range, m.
        d_m, sigma_m : (M,) array_like, optional
            Ranges and their model std, m.
        anchor : (M,) int array_like, optional
            Row of each range's anchor in the anchor table; needed with the range-bias states
            (ignored without them).

        Returns
        -------
        float
            The epoch's NIS (nan when nothing was used); see also :attr:`dof`, :attr:`n_used`,
            :attr:`n_gated`.
        """
        a, d, s = _checked_ranges("TcEkf.update", anchor_xy_m, d_m, sigma_m)
        ai = self._anchor("TcEkf.update", anchor, len(d))
        e1, d1 = self._pdr(float(v_mps), float(heading_rad))
        e2, nu, ng, _ = self._ranges(a, d, s, ai)
        e, dof = K.epoch_nis(e1, d1, e2, nu)
        self.nis, self.dof, self.n_used, self.n_gated = float(e), int(dof), nu, ng
        return self.nis

    def update_pdr(self, v_mps: float, heading_rad: float) -> float:
        """Only the PDR speed / heading rows (NaN = absent). Returns their NIS."""
        e, dof = self._pdr(float(v_mps), float(heading_rad))
        self.nis, self.dof, self.n_used, self.n_gated = e, dof, 0, 0
        return self.nis

    def update_ranges(self, anchor_xy_m: ArrayLike, d_m: ArrayLike, sigma_m: ArrayLike,
                      anchor: ArrayLike | None = None) -> tuple[float, int, int]:
        """Only the ranges (see :meth:`update`). Returns ``(nis_sum, n_used, n_gated)``."""
        a, d, s = _checked_ranges("TcEkf.update_ranges", anchor_xy_m, d_m, sigma_m)
        ai = self._anchor("TcEkf.update_ranges", anchor, len(d))
        e, nu, ng, _ = self._ranges(a, d, s, ai)
        self.nis = e if nu else np.nan
        self.dof, self.n_used, self.n_gated = nu, nu, ng
        return self.nis, nu, ng

# ------------------------------------------------------------------------------ batch runner


@dataclass(frozen=True, eq=False)
class TcEkfRun:
    """Result of :func:`run_ekf_tc`, one row per epoch.

    Attributes
    ----------
    t_s : (n,) float
    x : (n, m) float
        Posterior ``[x_m, y_m, v_mps, heading_rad, heading_bias_rad]`` (``m = 5``), followed by
        the per-anchor range biases ``beta_j`` (m) with the range-bias states (``m = 5 + N``).
    P : (n, m, m) float
    nis : (n,) float
        Sum of the scalar NIS of the epoch's rows (nan when none was used).
    dof : (n,) int
        Rows used (PDR rows + ranges used).
    n_ranges_used, n_ranges_gated : (n,) int
        Ranges applied / rejected by the gate.
    range_used : (M,) bool
        Per range of the input: applied or not.
    process_q_per_s, process_tau_s : (m,) float
        The process model the run used, in the layout of
        :func:`pocketnav.fusion.smoother.rts_smooth` (:meth:`TcEkfConfig.process_model`), so that
        ``rts_smooth(run)`` smooths it with the right model (the range biases decay).
    """

    t_s: FloatArray
    x: FloatArray
    P: FloatArray
    nis: FloatArray
    dof: IntArray
    n_ranges_used: IntArray
    n_ranges_gated: IntArray
    range_used: NDArray[np.bool_]
    process_q_per_s: FloatArray | None = None
    process_tau_s: FloatArray | None = None

    @property
    def range_bias_m(self) -> FloatArray:
        """(n, N) posterior range bias of each anchor of the table, m (N = 0 without them)."""
        return self.x[:, 5:]


def run_ekf_tc(x0: ArrayLike, t0_s: float, t_s: ArrayLike, v_mps: ArrayLike, heading_rad: ArrayLike,
               offsets: ArrayLike, anchor_xy_m: ArrayLike, d_m: ArrayLike, sigma_m: ArrayLike,
               config: TcEkfConfig | None = None, anchor: ArrayLike | None = None,
               n_anchors: int | None = None) -> TcEkfRun:
    """Batch tightly-coupled EKF: per epoch ``k``, ``predict(t_s[k] - t_prev)`` then
    :meth:`TcEkf.update` with ``v_mps[k]``, ``heading_rad[k]`` and the ranges
    ``offsets[k]:offsets[k + 1]`` (the same compiled kernels as the streaming filter).

    Parameters
    ----------
    x0 : (4,) or (5,) float
        Initial state at ``t0_s``.
    t0_s : float
    t_s : (n,) float
        Epoch times, finite, non-decreasing, ``>= t0_s``.
    v_mps, heading_rad : (n,) float
        PDR speed and heading per epoch (NaN = absent).
    offsets : (n + 1,) int
        CSR offsets of the ranges.
    anchor_xy_m : (M, 2) float
    d_m, sigma_m : (M,) float
    config : TcEkfConfig, optional
    anchor : (M,) int, optional
        Row of each range's anchor in the anchor table; needed with the range-bias states
        (``config.range_bias_sigma_m > 0``), ignored otherwise.
    n_anchors : int, optional
        Size of the anchor table (the number of range-bias states); default ``max(anchor) + 1``.
    """
    cfg = TcEkfConfig() if config is None else config
    t = np.ascontiguousarray(np.asarray(t_s, dtype=float).reshape(-1))
    n = len(t)
    v = np.ascontiguousarray(np.asarray(v_mps, dtype=float).reshape(-1))
    h = np.ascontiguousarray(np.asarray(heading_rad, dtype=float).reshape(-1))
    if v.shape != (n,) or h.shape != (n,):
        raise InputError(f"run_ekf_tc: expected speed and heading of shape ({n},), got {v.shape}, {h.shape}")
    o = np.ascontiguousarray(np.asarray(offsets).reshape(-1))
    if not np.issubdtype(o.dtype, np.integer):
        raise InputError("run_ekf_tc: offsets must be integers")
    o = o.astype(np.int64)
    a, d, s = _checked_ranges("run_ekf_tc", anchor_xy_m, d_m, sigma_m)
    if o.shape != (n + 1,) or o[0] != 0 or o[-1] != len(d) or np.any(np.diff(o) < 0):
        raise InputError(f"run_ekf_tc: offsets must be ({n + 1},), start at 0, be non-decreasing and "
                         f"end at the number of ranges ({len(d)})")
    if n and (not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0) or t[0] < t0_s):
        raise InputError("run_ekf_tc: epoch times must be finite, non-decreasing and >= t0_s")
    ranges_par = {"range_k": float(cfg.range_k), "range_r0_m2": float(cfg.range_r0_m2),
                  "gate_chi2": float(cfg.gate_chi2), "huber_c": float(cfg.huber_c),
                  "nearest": float(cfg.order == "nearest"), "min_dist_m": float(cfg.min_dist_m)}
    z = np.zeros((n, 4))
    z[:, 2] = v
    z[:, 3] = h
    if not cfg.range_bias:
        f = TcEkf(x0, cfg)
        xs, Ps, nis, dof, _, nu, ng, used = batch(
            K.TIGHT, f.x, f.P, t0_s, t, z, f._r4[None], None, f._q,
            (o, a, np.zeros(len(d), dtype=np.int64), d, s), **ranges_par)
        q, tau = cfg.process_model()
        return TcEkfRun(t, xs, Ps, nis, dof, nu, ng, used, q, tau)
    if n_anchors is None:
        if anchor is None or np.size(anchor) == 0:
            raise InputError("run_ekf_tc: the range-bias states need anchor (one index per range) "
                             "or n_anchors")
        n_anchors = int(np.max(np.asarray(anchor))) + 1
    f = TcEkf(x0, cfg, n_anchors)
    ai = _checked_anchor("run_ekf_tc", anchor, len(d), f.n_bias)
    xs, Ps, nis, dof, _, nu, ng, used = batch(
        K.TIGHT_BIAS, f.x, f.P, t0_s, t, z, f._r4[None], None, f._q, (o, a, ai, d, s),
        r_v=float(cfg.r_v_m2ps2), r_psi=float(cfg.r_psi_rad2), inv_tau=1.0 / float(cfg.range_bias_tau_s),
        var_b=float(cfg.range_bias_sigma_m) ** 2, **ranges_par)
    q, tau = cfg.process_model(f.n_bias)
    return TcEkfRun(t, xs, Ps, nis, dof, nu, ng, used, q, tau)


def tc_track(inputs: Any, ranges: Any, name: str,
             config: TcEkfConfig | None = None) -> tuple[Trajectory, TcEkfRun]:
    """The tightly-coupled method ``name`` from prepared inputs.

    Parameters
    ----------
    inputs : pocketnav.fusion.methods.FusionInputs
        Gives the start pose, ``t0_s``, the epoch grid and the PDR speed / heading.
    ranges : pocketnav.rss.ranges.EpochRanges
        From :func:`pocketnav.rss.ranges.epoch_ranges` on the same session (same epoch grid).
    name : str
        Track name (``ekf-smart-tc`` / ``ekf-phone-tc``).
    config : TcEkfConfig, optional

    Returns
    -------
    (Trajectory, TcEkfRun)
        The track on the epoch grid with ``cov_m2``, ``v_mps``, ``heading_rad`` and ``extra`` =
        ``nis``, ``nis_dof``, ``n_ranges_used``, ``n_ranges_gated``, ``n_anchors``,
        ``heading_bias_rad`` (and, with the range-bias states, ``range_bias_rms_m``: the RMS of
        the anchors' bias estimates per epoch; the biases themselves are ``run.range_bias_m``).
    """
    cfg = TcEkfConfig() if config is None else config
    if inputs.imu is None or inputs.start_pose is None or inputs.v_mps is None \
            or inputs.heading_rad is None:
        raise InputError(f"{name}: needs the phone IMU (speed and heading)")
    if len(ranges.t_s) != len(inputs.t_s) or not np.allclose(ranges.t_s, inputs.t_s):
        raise InputError(f"{name}: the ranges are not on the session's epoch grid "
                         f"({len(ranges.t_s)} epochs for {len(inputs.t_s)})")
    x0 = np.array([inputs.start_pose[0], inputs.start_pose[1], 0.0, inputs.start_pose[2]])
    n_tab = ranges.n_anchor_table
    if n_tab is None:
        n_tab = int(ranges.anchor.max()) + 1 if len(ranges) else 1
    run = run_ekf_tc(x0, inputs.t0_s, inputs.t_s, inputs.v_mps, inputs.heading_rad,
                     ranges.offsets, ranges.anchor_xy_m, ranges.d_m, ranges.sigma_m, cfg,
                     anchor=ranges.anchor, n_anchors=max(n_tab, 1))
    extra = {"nis": run.nis, "nis_dof": run.dof.astype(float),
             "n_ranges_used": run.n_ranges_used.astype(float),
             "n_ranges_gated": run.n_ranges_gated.astype(float),
             "n_anchors": ranges.n_anchors.astype(float), "heading_bias_rad": run.x[:, 4]}
    if cfg.range_bias:
        extra["range_bias_rms_m"] = np.sqrt(np.mean(run.range_bias_m ** 2, axis=1))
    tr = Trajectory(run.t_s, run.x[:, 0], run.x[:, 1], name, cov_m2=run.P[:, :2, :2],
                    v_mps=run.x[:, 2], heading_rad=run.x[:, 3], extra=extra)
    return tr, run
