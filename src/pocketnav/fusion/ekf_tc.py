"""Beyond the paper: a tightly-coupled EKF (methods ``ekf-phone-tc``, ``ekf-smart-tc``).

The paper's EKF (:mod:`pocketnav.fusion.ekf`) is *loosely* coupled: each epoch's ranges are first
turned into a WLS fix, which exists only when at least three distinct anchors were heard, and the
fix enters the filter as a position measurement. Here the filter takes the individual ranges
themselves, so an epoch with one or two anchors still corrects the position (along the directions
to those anchors), and one bad range costs one scalar update, not a whole fix.

Model
-----
State ``s = [x_m, y_m, v_mps, psi_rad, b_rad]`` and prediction exactly as the heading-bias EKF
(:mod:`pocketnav.fusion.ekf_hb`; the same compiled kernel
:func:`pocketnav.fusion.ekf._predict_kernel`)::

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

Each scalar update is the Joseph form of :func:`pocketnav.fusion.ekf._joseph_correct`, the state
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
:data:`TC_GRID`. The epoch's
NIS is the sum of the scalar NIS of every measurement used, with ``dof`` = the number of rows used
(2 + ranges used); under a consistent model it is ``chi2(dof)``.

Streaming :class:`TcEkf` (``predict(T_s)``, ``update(v_mps, heading_rad, anchor_xy_m, d_m,
sigma_m, anchor=None)``, or separately ``update_pdr`` / ``update_ranges``) and batch
:func:`run_ekf_tc` run the same compiled kernels, bit for bit. :func:`epoch_ranges` builds the per-epoch ranges of a session
from the RSS code (:func:`pocketnav.rss.fixes.wls_result` + :func:`pocketnav.rss.fixes.estimate_ranges`),
:func:`tc_track` makes the method's :class:`~pocketnav.records.Trajectory` and
:func:`tune_tc_on_calibration` tunes the configuration on a calibration walk. Results and the
tuning are documented in ``docs/fusion_tc.md``.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import ConfigError, InputError
from pocketnav.frames import wrap_angle
from pocketnav.fusion.ekf import (
    ConfigDict,
    StreamingFilter,
    _cv_jacobian,
    _joseph_correct,
    _predict_kernel,
    _wrap,
)
from pocketnav.fusion.ekf_hb import _update_hb
from pocketnav.fusion.tuning import TuningResult
from pocketnav.records import Trajectory

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

TC_METHODS = ("ekf-phone-tc", "ekf-smart-tc", "ekf-smart-pl-tc")
"""The tightly-coupled methods; each takes the ranges of the WLS method in :data:`RANGES_OF`:
the phone's path-loss ranges, the paper's two-receiver GMM ranges (cases A/B/C), and both
receivers' measurements each ranged by its own path-loss model (no pairing, no GMM)."""

RANGES_OF = {"ekf-phone-tc": "wls-phone", "ekf-smart-tc": "wls-smart",
             "ekf-smart-pl-tc": "wls-smart-pl"}
"""method -> the WLS method whose devices and ranging give its ranges."""

ORDERS = ("nearest", "given")


@dataclass(frozen=True)
class TcEkfConfig(ConfigDict):
    """Configuration of the tightly-coupled EKF (see the module docstring for the model).

    Defaults: the choice of :func:`tune_tc_on_calibration` (one configuration shared by
    ``ekf-phone-tc`` and ``ekf-smart-tc``, the study's grid) on the simulated replica's calibration
    walk with the scenario's seed (``docs/fusion_tc.md`` gives the command); the evaluation paths
    were never used. ``pocketnav calibrate`` re-tunes them for every model (:data:`TC_GRID`, all of
    :data:`TC_METHODS`) and the methods use the model's values. ``q_v``, ``q_psi``, ``r_v``, ``r_psi`` and the initial variances are not searched: they
    are the heading-bias EKF's values (``q_psi`` and ``r_psi`` from its grid
    :data:`pocketnav.fusion.tuning.HB_GRID`).

    Attributes
    ----------
    q_xy_m2ps, q_v_m2ps3, q_psi_rad2ps, q_bias_rad2ps : float
        Process noise per second of prediction: position (m^2/s), speed ((m/s)^2/s), heading
        (rad^2/s), PDR heading bias (random walk, rad^2/s).
    r_v_m2ps2, r_psi_rad2 : float
        Variance of the PDR speed ((m/s)^2) and of the PDR heading (rad^2).
    range_k : float
        Scale of the ranging model's std in the range variance ``R_i = (k sigma_i)^2 + r0``.
    range_r0_m2 : float
        Additive range variance, m^2 (a floor for ranges the model is over-confident about).
    gate_chi2 : float
        Reject a range whose ``y_i^2 / S_i`` exceeds this (1 dof; 0 disables: 6.63 is the 0.99
        quantile, 10.83 the 0.999 quantile).
    huber_c : float
        Huber threshold on ``|y_i| / sqrt(S_i)`` above which ``R_i`` is inflated (0 disables).
    order : {"nearest", "given"}
        Order of the sequential range updates within an epoch.
    min_dist_m : float
        Floor of ``|p - a_i|`` in the Jacobian ``H_i``, m.
    p0_xy_m2, p0_v_m2ps2, p0_psi_rad2, p0_bias_rad2 : float
        Initial variances around the start pose.
    """

    q_xy_m2ps: float = 0.003
    q_v_m2ps3: float = 0.05
    q_psi_rad2ps: float = 0.2
    q_bias_rad2ps: float = 1e-5
    r_v_m2ps2: float = 0.04
    r_psi_rad2: float = 0.04
    range_k: float = 2.0
    range_r0_m2: float = 0.0
    gate_chi2: float = 3.84
    huber_c: float = 0.0
    order: str = "given"
    min_dist_m: float = 0.5
    p0_xy_m2: float = 1.0
    p0_v_m2ps2: float = 0.25
    p0_psi_rad2: float = 0.04
    p0_bias_rad2: float = 0.01
    range_bias_sigma_m: float = 0.0
    range_bias_tau_s: float = 60.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "order":
                if v not in ORDERS:
                    raise ConfigError(f"TcEkfConfig.order: expected one of {ORDERS}, got {v!r}")
                continue
            if isinstance(v, bool):
                raise ConfigError(f"TcEkfConfig.{f.name}: expected a number, got {v!r}")
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise ConfigError(f"TcEkfConfig.{f.name}: expected a number, got {v!r}") from None
            positive = f.name.startswith(("r_v", "r_psi", "p0_")) or f.name in ("range_k", "min_dist_m",
                                                                      "range_bias_tau_s")
            if not np.isfinite(fv) or fv < 0 or (fv == 0 and positive):
                raise ConfigError(f"TcEkfConfig.{f.name}: expected a finite "
                                  f"{'positive' if positive else 'non-negative'} number, got {v!r}")

    @property
    def q_per_s(self) -> FloatArray:
        """(5,) diagonal of Q per second."""
        return np.array([self.q_xy_m2ps, self.q_xy_m2ps, self.q_v_m2ps3, self.q_psi_rad2ps,
                         self.q_bias_rad2ps])

    @property
    def p0_diag(self) -> FloatArray:
        """(5,) diagonal of the initial covariance."""
        return np.array([self.p0_xy_m2, self.p0_xy_m2, self.p0_v_m2ps2, self.p0_psi_rad2,
                         self.p0_bias_rad2])

    @property
    def range_bias(self) -> bool:
        """Whether the per-anchor range-bias states are on (``range_bias_sigma_m > 0``)."""
        return self.range_bias_sigma_m > 0

    def process_model(self, n_anchors: int = 0) -> tuple[FloatArray, FloatArray]:
        """``(q_per_s, tau_s)``, each ``(5 + n_anchors,)``: the process model in the layout of
        :func:`pocketnav.fusion.smoother.rts_smooth`. The first five states are random walks
        (``tau = inf``, ``Q_ii = q_i T``); a bias state is a Gauss-Markov process with
        ``tau = range_bias_tau_s`` and ``q = 2 sigma^2 / tau`` (so ``Q_ii = q tau / 2 (1 -
        exp(-2 T / tau)) = sigma^2 (1 - exp(-2 T / tau))``)."""
        nb = int(n_anchors) if self.range_bias else 0
        q = np.r_[self.q_per_s, np.full(nb, 2.0 * self.range_bias_sigma_m ** 2 / self.range_bias_tau_s)]
        tau = np.r_[np.full(5, np.inf), np.full(nb, float(self.range_bias_tau_s))]
        return q, tau

    @property
    def r_pdr(self) -> FloatArray:
        """(4, 4) measurement covariance in the layout of the heading-bias EKF's update
        (``[x, y, v, psi_pdr]``; only the speed and heading entries are used)."""
        return np.diag([1.0, 1.0, self.r_v_m2ps2, self.r_psi_rad2])


# ------------------------------------------------------------------------------ compiled kernels


@njit(cache=True)
def _update_ranges_kernel(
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
        dx = x[0] - anchor_xy[i, 0]
        dy = x[1] - anchor_xy[i, 1]
        rho = np.sqrt(dx * dx + dy * dy)
        rf = max(rho, min_dist)
        H[0, 0] = dx / rf
        H[0, 1] = dy / rf
        r = (range_k * sigma[i]) ** 2 + r0
        y[0] = d[i] - rho
        s = (H[0, 0] * (P[0, 0] * H[0, 0] + P[0, 1] * H[0, 1])
             + H[0, 1] * (P[1, 0] * H[0, 0] + P[1, 1] * H[0, 1]) + r)
        nu2 = y[0] * y[0] / s
        if gate_chi2 > 0.0 and nu2 > gate_chi2:
            n_gated += 1
            continue
        if huber_c > 0.0 and nu2 > huber_c * huber_c:
            r = r * np.sqrt(nu2) / huber_c
        Rm[0, 0] = r
        nis += _joseph_correct(x, P, H, y, Rm)
        x[3] = _wrap(x[3])
        x[4] = _wrap(x[4])
        used[i] = True
        n_used += 1
    return nis, n_used, n_gated


@njit(cache=True)
def _pdr_kernel(x: FloatArray, P: FloatArray, v: float, psi: float, R4: FloatArray) -> tuple[float, int]:
    """In place: the heading-bias EKF's speed / heading rows (NaN = absent row)."""
    z = np.zeros(4)
    mask = np.zeros(4, dtype=np.bool_)
    if np.isfinite(v):
        z[2] = v
        mask[2] = True
    if np.isfinite(psi):
        z[3] = psi
        mask[3] = True
    return _update_hb(x, P, z, R4, mask)


@njit(cache=True)
def _epoch_kernel(x, P, v, psi, R4, anchor_xy, d, sigma, range_k, r0, gate_chi2,  # noqa: ANN001, ANN202
                  huber_c, nearest, min_dist, used):
    """One epoch's update: PDR rows then the ranges. Returns ``(nis, dof, n_used, n_gated)``."""
    e1, d1 = _pdr_kernel(x, P, v, psi, R4)
    e2, nu, ng = _update_ranges_kernel(x, P, anchor_xy, d, sigma, range_k, r0, gate_chi2, huber_c,
                                       nearest, min_dist, used)
    dof = d1 + nu
    nis = np.nan
    if dof > 0:
        nis = (e1 if d1 > 0 else 0.0) + e2
    return nis, dof, nu, ng


@njit(cache=True)
def _run_tc(x0, P0, t0_s, t_s, v, psi, R4, q_per_s, offsets, anchor_xy, d, sigma,  # noqa: ANN001, ANN202
            range_k, r0, gate_chi2, huber_c, nearest, min_dist):
    n = t_s.shape[0]
    xs = np.empty((n, 5))
    Ps = np.empty((n, 5, 5))
    nis = np.empty(n)
    dof = np.empty(n, dtype=np.int64)
    n_used = np.empty(n, dtype=np.int64)
    n_gated = np.empty(n, dtype=np.int64)
    used = np.zeros(d.shape[0], dtype=np.bool_)
    x = x0.copy()
    P = P0.copy()
    t_prev = t0_s
    for k in range(n):
        T = t_s[k] - t_prev
        if T > 0.0:
            _predict_kernel(x, P, T, q_per_s)
        t_prev = t_s[k]
        a, b = offsets[k], offsets[k + 1]
        e, dd, nu, ng = _epoch_kernel(x, P, v[k], psi[k], R4, anchor_xy[a:b], d[a:b], sigma[a:b],
                                      range_k, r0, gate_chi2, huber_c, nearest, min_dist,
                                      used[a:b])
        nis[k] = e
        dof[k] = dd
        n_used[k] = nu
        n_gated[k] = ng
        xs[k] = x
        Ps[k] = P
    return xs, Ps, nis, dof, n_used, n_gated, used


# ---------------------------------------------------- compiled kernels: with range-bias states
# State [x, y, v, psi, b, beta_0 .. beta_{N-1}]; the 5-state kernels above stay untouched (and
# bit-identical) for the filter without biases.


@njit(cache=True)
def _predict_bias_kernel(x: FloatArray, P: FloatArray, T: float, q_per_s: FloatArray,
                         phi: float, q_b: float) -> None:
    """In place: the 5-state prediction (exactly :func:`_predict_kernel` on the first block), the
    biases' Gauss-Markov decay ``beta+ = phi beta`` with ``Q_b = q_b I``, and the cross block
    ``F5 P_5b phi`` (the full ``F P F^T + Q`` with ``F = diag(F5, phi I)``)."""
    n = x.shape[0]
    F5 = _cv_jacobian(x[:5], T)
    x5 = x[:5].copy()
    P5 = P[:5, :5].copy()
    _predict_kernel(x5, P5, T, q_per_s)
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
def _predict_bias_step(x: FloatArray, P: FloatArray, T: float, q_per_s: FloatArray,
                       inv_tau: float, var_b: float) -> None:
    """:func:`_predict_bias_kernel` with ``phi = exp(-T / tau)``, ``q_b = var_b (1 - phi^2)``
    (one compiled place for both drivers, so streaming == batch bit for bit)."""
    phi = np.exp(-T * inv_tau)
    _predict_bias_kernel(x, P, T, q_per_s, phi, var_b * (1.0 - phi * phi))


@njit(cache=True)
def _scalar_correct(x: FloatArray, P: FloatArray, idx: IntArray, hv: FloatArray, y: float,
                    r: float) -> float:
    """In place: scalar EKF update with a sparse row ``H`` (values ``hv`` at columns ``idx``).

    The Joseph form ``(I - K H) P (I - K H)^T + K r K^T`` expanded for one row, ``P - K u^T - u
    K^T + s K K^T`` with ``u = P H^T``, ``s = H u + r``, ``K = u / s`` (O(n^2) instead of the
    dense O(n^3)), symmetrised. Returns the NIS ``y^2 / s``."""
    n = x.shape[0]
    u = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for a in range(idx.shape[0]):
            acc += P[i, idx[a]] * hv[a]
        u[i] = acc
    hph = 0.0
    for a in range(idx.shape[0]):
        hph += hv[a] * u[idx[a]]
    s = hph + r
    K = u / s
    for i in range(n):
        x[i] = x[i] + K[i] * y
    for i in range(n):
        for j in range(i, n):
            a1 = P[i, j] - K[i] * u[j] - u[i] * K[j] + s * K[i] * K[j]
            a2 = P[j, i] - K[j] * u[i] - u[j] * K[i] + s * K[j] * K[i]
            v = 0.5 * (a1 + a2)
            P[i, j] = v
            P[j, i] = v
    return y * y / s


@njit(cache=True)
def _pdr_bias_kernel(x: FloatArray, P: FloatArray, v: float, psi: float, r_v: float,
                     r_psi: float) -> tuple[float, int]:
    """In place: the PDR speed and heading rows (``psi_pdr = psi + b``, residual wrapped) as two
    sequential scalar updates (R is diagonal, so this is the joint update of :func:`_pdr_kernel`);
    NaN = absent row. Returns ``(nis, rows)``."""
    nis = 0.0
    m = 0
    if np.isfinite(v):
        nis += _scalar_correct(x, P, np.array([2]), np.array([1.0]), v - x[2], r_v)
        x[3] = _wrap(x[3])
        x[4] = _wrap(x[4])
        m += 1
    if np.isfinite(psi):
        nis += _scalar_correct(x, P, np.array([3, 4]), np.array([1.0, 1.0]),
                               _wrap(psi - (x[3] + x[4])), r_psi)
        x[3] = _wrap(x[3])
        x[4] = _wrap(x[4])
        m += 1
    if m == 0:
        return np.nan, 0
    return nis, m


@njit(cache=True)
def _update_ranges_bias_kernel(
    x: FloatArray, P: FloatArray, anchor_xy: FloatArray, anchor: IntArray, d: FloatArray,
    sigma: FloatArray, range_k: float, r0: float, gate_chi2: float, huber_c: float, nearest: bool,
    min_dist: float, used: NDArray[np.bool_],
) -> tuple[float, int, int]:
    """:func:`_update_ranges_kernel` with ``h_i = |p - a_i| + beta_anchor(i)`` (state
    ``5 + anchor[i]``)."""
    m = d.shape[0]
    order = np.argsort(d, kind="mergesort") if nearest else np.arange(m)
    idx = np.zeros(3, dtype=np.int64)
    hv = np.zeros(3)
    nis = 0.0
    n_used = 0
    n_gated = 0
    for jj in range(m):
        i = order[jj]
        used[i] = False
        b = 5 + anchor[i]
        dx = x[0] - anchor_xy[i, 0]
        dy = x[1] - anchor_xy[i, 1]
        rho = np.sqrt(dx * dx + dy * dy)
        rf = max(rho, min_dist)
        idx[0], idx[1], idx[2] = 0, 1, b
        hv[0], hv[1], hv[2] = dx / rf, dy / rf, 1.0
        r = (range_k * sigma[i]) ** 2 + r0
        y = d[i] - rho - x[b]
        s = r
        for a in range(3):
            for c in range(3):
                s += hv[a] * P[idx[a], idx[c]] * hv[c]
        nu2 = y * y / s
        if gate_chi2 > 0.0 and nu2 > gate_chi2:
            n_gated += 1
            continue
        if huber_c > 0.0 and nu2 > huber_c * huber_c:
            r = r * np.sqrt(nu2) / huber_c
        nis += _scalar_correct(x, P, idx, hv, y, r)
        x[3] = _wrap(x[3])
        x[4] = _wrap(x[4])
        used[i] = True
        n_used += 1
    return nis, n_used, n_gated


@njit(cache=True)
def _epoch_bias_kernel(x, P, v, psi, r_v, r_psi, anchor_xy, anchor, d, sigma, range_k, r0,  # noqa: ANN001, ANN202
                       gate_chi2, huber_c, nearest, min_dist, used):
    """:func:`_epoch_kernel` with the range-bias states."""
    e1, d1 = _pdr_bias_kernel(x, P, v, psi, r_v, r_psi)
    e2, nu, ng = _update_ranges_bias_kernel(x, P, anchor_xy, anchor, d, sigma, range_k, r0,
                                            gate_chi2, huber_c, nearest, min_dist, used)
    dof = d1 + nu
    nis = np.nan
    if dof > 0:
        nis = (e1 if d1 > 0 else 0.0) + e2
    return nis, dof, nu, ng


@njit(cache=True)
def _run_tc_bias(x0, P0, t0_s, t_s, v, psi, r_v, r_psi, q_per_s, inv_tau, q_b_stat, offsets,  # noqa: ANN001, ANN202
                 anchor_xy, anchor, d, sigma, range_k, r0, gate_chi2, huber_c, nearest, min_dist):
    n = t_s.shape[0]
    m = x0.shape[0]
    xs = np.empty((n, m))
    Ps = np.empty((n, m, m))
    nis = np.empty(n)
    dof = np.empty(n, dtype=np.int64)
    n_used = np.empty(n, dtype=np.int64)
    n_gated = np.empty(n, dtype=np.int64)
    used = np.zeros(d.shape[0], dtype=np.bool_)
    x = x0.copy()
    P = P0.copy()
    t_prev = t0_s
    for k in range(n):
        T = t_s[k] - t_prev
        if T > 0.0:
            _predict_bias_step(x, P, T, q_per_s, inv_tau, q_b_stat)
        t_prev = t_s[k]
        a, b = offsets[k], offsets[k + 1]
        e, dd, nu, ng = _epoch_bias_kernel(x, P, v[k], psi[k], r_v, r_psi, anchor_xy[a:b],
                                           anchor[a:b], d[a:b], sigma[a:b], range_k, r0,
                                           gate_chi2, huber_c, nearest, min_dist, used[a:b])
        nis[k] = e
        dof[k] = dd
        n_used[k] = nu
        n_gated[k] = ng
        xs[k] = x
        Ps[k] = P
    return xs, Ps, nis, dof, n_used, n_gated, used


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

    def _propagate(self, T_s: float) -> None:
        """The prediction of :meth:`StreamingFilter.predict`: with the range-bias states, the
        decaying bias block too."""
        if self.n_bias:
            c = self.config
            _predict_bias_step(self.x, self.P, T_s, self._q, 1.0 / float(c.range_bias_tau_s),
                               float(c.range_bias_sigma_m) ** 2)
        else:
            _predict_kernel(self.x, self.P, T_s, self._q)

    def _ranges(self, a: FloatArray, d: FloatArray, s: FloatArray,
                anchor: ArrayLike | None = None) -> tuple[float, int, int, NDArray[np.bool_]]:
        c = self.config
        used = np.zeros(len(d), dtype=np.bool_)
        if self.n_bias:
            ai = _checked_anchor("TcEkf.update_ranges", anchor, len(d), self.n_bias)
            e, nu, ng = _update_ranges_bias_kernel(self.x, self.P, a, ai, d, s, float(c.range_k),
                                                   float(c.range_r0_m2), float(c.gate_chi2),
                                                   float(c.huber_c), c.order == "nearest",
                                                   float(c.min_dist_m), used)
        else:
            e, nu, ng = _update_ranges_kernel(self.x, self.P, a, d, s, float(c.range_k),
                                              float(c.range_r0_m2), float(c.gate_chi2),
                                              float(c.huber_c), c.order == "nearest",
                                              float(c.min_dist_m), used)
        return float(e), int(nu), int(ng), used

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
        c = self.config
        used = np.zeros(len(d), dtype=np.bool_)
        if self.n_bias:
            ai = _checked_anchor("TcEkf.update", anchor, len(d), self.n_bias)
            e, dof, nu, ng = _epoch_bias_kernel(
                self.x, self.P, float(v_mps), float(heading_rad), float(c.r_v_m2ps2),
                float(c.r_psi_rad2), a, ai, d, s, float(c.range_k), float(c.range_r0_m2),
                float(c.gate_chi2), float(c.huber_c), c.order == "nearest", float(c.min_dist_m),
                used)
            self.nis, self.dof, self.n_used, self.n_gated = float(e), int(dof), int(nu), int(ng)
            return self.nis
        e, dof, nu, ng = _epoch_kernel(self.x, self.P, float(v_mps), float(heading_rad), self._r4,
                                       a, d, s, float(c.range_k), float(c.range_r0_m2),
                                       float(c.gate_chi2), float(c.huber_c), c.order == "nearest",
                                       float(c.min_dist_m), used)
        self.nis, self.dof, self.n_used, self.n_gated = float(e), int(dof), int(nu), int(ng)
        return self.nis

    def update_pdr(self, v_mps: float, heading_rad: float) -> float:
        """Only the PDR speed / heading rows (NaN = absent). Returns their NIS."""
        if self.n_bias:
            c = self.config
            e, dof = _pdr_bias_kernel(self.x, self.P, float(v_mps), float(heading_rad),
                                      float(c.r_v_m2ps2), float(c.r_psi_rad2))
        else:
            e, dof = _pdr_kernel(self.x, self.P, float(v_mps), float(heading_rad), self._r4)
        self.nis, self.dof, self.n_used, self.n_gated = float(e), int(dof), 0, 0
        return self.nis

    def update_ranges(self, anchor_xy_m: ArrayLike, d_m: ArrayLike, sigma_m: ArrayLike,
                      anchor: ArrayLike | None = None) -> tuple[float, int, int]:
        """Only the ranges (see :meth:`update`). Returns ``(nis_sum, n_used, n_gated)``."""
        a, d, s = _checked_ranges("TcEkf.update_ranges", anchor_xy_m, d_m, sigma_m)
        e, nu, ng, _ = self._ranges(a, d, s, anchor)
        self.nis = e if nu else np.nan
        self.dof, self.n_used, self.n_gated = nu, nu, ng
        return self.nis, nu, ng

# ------------------------------------------------------------------------------ ranges per epoch


@dataclass(frozen=True, eq=False)
class EpochRanges:
    """Ranges per epoch in compressed (CSR) layout on a session's epoch grid.

    Attributes
    ----------
    t_s : (n,) float
        Epoch times (:func:`pocketnav.epochs.epoch_times`), s.
    offsets : (n + 1,) int
        Ranges of epoch ``k`` are rows ``offsets[k]:offsets[k + 1]``.
    anchor_xy_m : (M, 2) float
        Position of each range's anchor, m.
    d_m, sigma_m : (M,) float
        Range and the ranging model's std, m.
    anchor : (M,) int
        Row of the anchor in the session's anchor table.
    case : (M,) int
        Observation case (0 = A, both devices; 1 = B, phone; 2 = C, watch).
    method : str
        The WLS method whose devices and ranging were used (``wls-smart`` / ``wls-phone``).
    notes : list of str
        Why there are no ranges, when there are none.
    n_anchor_table : int or None
        Rows of the session's anchor table (the number of range-bias states); None: unknown
        (``max(anchor) + 1`` is used).
    """

    t_s: FloatArray
    offsets: IntArray
    anchor_xy_m: FloatArray
    d_m: FloatArray
    sigma_m: FloatArray
    anchor: IntArray
    case: IntArray
    method: str
    notes: list[str] = field(default_factory=list)
    n_anchor_table: int | None = None

    def __post_init__(self) -> None:
        n, m = len(self.t_s), len(self.d_m)
        o = self.offsets
        if (o.shape != (n + 1,) or o[0] != 0 or o[-1] != m or np.any(np.diff(o) < 0)
                or self.anchor_xy_m.shape != (m, 2) or self.sigma_m.shape != (m,)):
            raise InputError(f"EpochRanges: inconsistent CSR layout (offsets {o.shape}, {m} ranges, "
                             f"{n} epochs)")
        if self.n_anchor_table is not None and m and int(np.max(self.anchor)) >= self.n_anchor_table:
            raise InputError(f"EpochRanges: anchor index {int(np.max(self.anchor))} outside the "
                             f"anchor table ({self.n_anchor_table} rows)")

    def __len__(self) -> int:
        return len(self.d_m)

    @property
    def n_per_epoch(self) -> IntArray:
        """(n,) ranges per epoch."""
        return np.diff(self.offsets)

    @property
    def n_anchors(self) -> IntArray:
        """(n,) distinct anchors per epoch."""
        ep = np.repeat(np.arange(len(self.t_s)), self.n_per_epoch)
        out = np.zeros(len(self.t_s), dtype=np.int64)
        if len(self.d_m):
            u = np.unique(np.column_stack([ep, self.anchor]), axis=0)
            np.add.at(out, u[:, 0], 1)
        return out

    @classmethod
    def empty(cls, t_s: ArrayLike, method: str, note: str,
              n_anchor_table: int | None = None) -> EpochRanges:
        t = np.asarray(t_s, dtype=float)
        return cls(t, np.zeros(len(t) + 1, dtype=np.int64), np.zeros((0, 2)), np.zeros(0),
                   np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), method,
                   [note], n_anchor_table)


def epoch_ranges(session: Any, model: Any, method: str = "wls-smart",
                 gmm_method: str | None = None, ranged: Any = None) -> EpochRanges:
    """The ranges the tightly-coupled EKF uses on ``session``, per epoch.

    The observations are those of the WLS method ``method`` (:func:`pocketnav.rss.fixes.wls_result`:
    paired per epoch and anchor, rows without a ranging model dropped); each gets its range and std
    from :func:`pocketnav.rss.fixes.estimate_ranges` with that method's ranging (``"wls-smart"``:
    the per-case GMMs, MAP distance and conditional std; ``"wls-phone"``: the phone's path-loss
    model).

    Parameters
    ----------
    session : Session
    model : PositioningModel or None
    method : {"wls-smart", "wls-phone", "wls-phone-gmm", "wls-smart-pl"}
    gmm_method : {"map", "mean"}, optional
        GMM distance estimator (default: the WLS fixes', :class:`pocketnav.rss.fixes.WlsConfig`,
        i.e. the paper's MAP); ``"mean"`` gives the conditional mean ``E[d | r]``, the minimum-
        variance estimate that goes with the conditional std. Ignored by path-loss ranging.
    ranged : pocketnav.rss.fixes.RangedObservations, optional
        The session's ranged observations for ``method`` when already computed (the WLS fixes of
        the same method use them too; :func:`pocketnav.fusion.methods.prepare_inputs` shares them);
        ``gmm_method`` is then the one they were computed with.

    Returns
    -------
    EpochRanges
        On the session's epoch grid; empty (with a note) when there is no model, no anchors table
        or no WiFi from the method's devices.
    """
    from pocketnav.epochs import EPOCH_S, epoch_times, n_epochs
    from pocketnav.rss.fixes import METHODS, WlsConfig, ranged_observations

    if method not in METHODS:
        raise ConfigError(f"epoch_ranges: unknown method {method!r} (expected one of {sorted(METHODS)})")
    devices, ranging = METHODS[method]
    t0 = session.t_start_s
    epoch_s = model.rss.epoch_s if model is not None else EPOCH_S
    t = epoch_times(t0, n_epochs(t0, session.t_end_s, epoch_s), epoch_s)
    if model is None:
        return EpochRanges.empty(t, method, f"{method}: no positioning model: no ranges")
    if session.anchors is None or len(session.anchors) == 0:
        return EpochRanges.empty(t, method, f"{method}: no anchors table in the session: no ranges")
    if not any(d in session.wifi and len(session.wifi[d]) for d in devices) or \
            (devices == ("phone",) and not ("phone" in session.wifi and len(session.wifi["phone"]))):
        return EpochRanges.empty(t, method, f"{method}: no WiFi from {' or '.join(devices)} in the "
                                            "session: no ranges", len(session.anchors))
    if ranged is None:
        ranged = ranged_observations(session, model, method,
                                     WlsConfig() if gmm_method is None else WlsConfig(gmm_method=gmm_method))
    t_w, obs, d, s = ranged.t_s, ranged.obs, ranged.d_m, ranged.sigma_m
    offsets = np.searchsorted(obs.epoch, np.arange(len(t_w) + 1)).astype(np.int64)
    notes = [] if len(d) else [f"{method}: no anchor was heard in any epoch"]
    return EpochRanges(np.asarray(t_w, float), offsets,
                       np.ascontiguousarray(session.anchors.xy_m[obs.anchor], dtype=float),
                       np.ascontiguousarray(d, dtype=float), np.ascontiguousarray(s, dtype=float),
                       obs.anchor.astype(np.int64), obs.case.astype(np.int64), method, notes,
                       len(session.anchors))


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
    if not cfg.range_bias:
        f = TcEkf(x0, cfg)
        xs, Ps, nis, dof, nu, ng, used = _run_tc(
            f.x, f.P, float(t0_s), t, v, h, f._r4, f._q, o, a, d, s, float(cfg.range_k),
            float(cfg.range_r0_m2), float(cfg.gate_chi2), float(cfg.huber_c),
            cfg.order == "nearest", float(cfg.min_dist_m))
        q, tau = cfg.process_model()
        return TcEkfRun(t, xs, Ps, nis, dof, nu, ng, used, q, tau)
    if n_anchors is None:
        if anchor is None or np.size(anchor) == 0:
            raise InputError("run_ekf_tc: the range-bias states need anchor (one index per range) "
                             "or n_anchors")
        n_anchors = int(np.max(np.asarray(anchor))) + 1
    f = TcEkf(x0, cfg, n_anchors)
    ai = _checked_anchor("run_ekf_tc", anchor, len(d), f.n_bias)
    xs, Ps, nis, dof, nu, ng, used = _run_tc_bias(
        f.x, f.P, float(t0_s), t, v, h, float(cfg.r_v_m2ps2), float(cfg.r_psi_rad2), f._q,
        1.0 / float(cfg.range_bias_tau_s), float(cfg.range_bias_sigma_m) ** 2, o, a, ai, d, s,
        float(cfg.range_k), float(cfg.range_r0_m2), float(cfg.gate_chi2), float(cfg.huber_c),
        cfg.order == "nearest", float(cfg.min_dist_m))
    q, tau = cfg.process_model(f.n_bias)
    return TcEkfRun(t, xs, Ps, nis, dof, nu, ng, used, q, tau)


def tc_track(inputs: Any, ranges: EpochRanges, name: str,
             config: TcEkfConfig | None = None) -> tuple[Trajectory, TcEkfRun]:
    """The tightly-coupled method ``name`` from prepared inputs.

    Parameters
    ----------
    inputs : pocketnav.fusion.methods.FusionInputs
        Gives the start pose, ``t0_s``, the epoch grid and the PDR speed / heading.
    ranges : EpochRanges
        From :func:`epoch_ranges` on the same session (same epoch grid).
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


# ------------------------------------------------------------------------------ tuning

TC_GRID: dict[str, tuple[Any, ...]] = {
    "range_k": (1.0, 2.0, 4.0),
    "range_r0_m2": (0.0, 4.0),
    "gate_chi2": (0.0, 3.84, 6.63, 10.83),
    "q_xy_m2ps": (0.003, 0.01, 0.05),
    "q_bias_rad2ps": (1e-6, 1e-5, 1e-4),
}
"""The grid searched by :func:`tune_tc_on_calibration` by default (other values: the base).

The robust options ``huber_c`` and ``order`` are not searched: over five seeds' calibration walks
they changed the best score by less than 0.01 m (``docs/fusion_tc.md``), and leaving them out makes
the search 6x shorter (216 points, ~2.5 s), short enough for every ``pocketnav calibrate``.

A numeric axis whose best value is on the grid's outer edge is extended geometrically (the ratio of
its two outermost values) up to ``max_extend`` steps, the other values held at the best point; an
axis whose lower edge is 0 ("off") is not extended below it."""


TcTuningResult = TuningResult
"""The tuning result type of :func:`tune_tc_on_calibration` (the loosely-coupled filters' own,
with a :class:`TcEkfConfig` as its ``config``)."""


def tune_tc_on_calibration(
    session: Any, model: Any, grid: Mapping[str, Sequence[Any]] | None = None,
    base: TcEkfConfig | None = None, methods: Sequence[str] = TC_METHODS,
    inputs: Any = None, ranges: Mapping[str, EpochRanges] | None = None, max_extend: int = 3,
) -> TcTuningResult:
    """Grid search of the tightly-coupled EKF's configuration on one calibration session.

    Mirrors :func:`pocketnav.fusion.tuning.tune_on_calibration`: the IMU track and the ranges are
    computed once, the filter re-run for every grid point, score = mean over ``methods`` of the
    RMSE on the walk against the exact truth when the session has it, else against the landmark
    reference (epochs inside the landmark span). One configuration is chosen for all ``methods``.
    Numeric axes whose best value is still on the (extended) grid's edge are reported in
    ``at_edge``.

    Parameters
    ----------
    session : Session
        The calibration walk (never an evaluation path).
    model : PositioningModel
        Calibrated on that walk.
    grid : mapping name -> values, optional
        Default :data:`TC_GRID`.
    base : TcEkfConfig, optional
        Values of the keys not in the grid.
    methods : sequence of str
        Subset of :data:`TC_METHODS`.
    inputs : FusionInputs, optional
        Prepared inputs of ``session`` (computed when absent).
    ranges : mapping method -> EpochRanges, optional
        Ranges of ``session`` (computed when absent).
    max_extend : int
        Steps of the edge extension (see :data:`TC_GRID`).
    """
    from pocketnav.evaluate import reference_positions, truth_positions
    from pocketnav.fusion.methods import prepare_inputs

    base = TcEkfConfig() if base is None else base
    grid = TC_GRID if grid is None else grid
    for m in methods:
        if m not in TC_METHODS:
            raise ConfigError(f"tune_tc_on_calibration: unknown method {m!r} (expected {TC_METHODS})")
    inp = prepare_inputs(session, model, ["imu"], strict=True) if inputs is None else inputs
    rng_of = {m: (ranges[m] if ranges is not None and m in ranges
                  else epoch_ranges(session, model, RANGES_OF[m])) for m in methods}
    if session.truth is not None:
        ref, against = truth_positions(session.truth, inp.t_s), "truth"
    elif session.landmarks is not None and len(session.landmarks) >= 2:
        ref, against = reference_positions(session.landmarks, inp.t_s), "landmark reference"
    else:
        raise InputError("tuning needs a calibration session with truth or landmarks", session.path)
    inside = np.all(np.isfinite(ref), axis=1)
    keys = list(grid)
    table: list[dict[str, Any]] = []
    best: tuple[float, TcEkfConfig] | None = None

    def score(cfg: TcEkfConfig) -> tuple[float, dict[str, float]]:
        rmses = {}
        for m in methods:
            tr, _ = tc_track(inp, rng_of[m], m, cfg)
            e = tr.xy_m[inside] - ref[inside]
            rmses[f"rmse_{m}"] = float(np.sqrt(np.mean(np.sum(e * e, axis=1))))
        return float(np.mean(list(rmses.values()))), rmses

    for values in itertools.product(*(grid[k] for k in keys)):
        point = dict(zip(keys, values, strict=True))
        cfg = base.replace(**point)
        sc, rmses = score(cfg)
        table.append({**point, "score_m": sc, **rmses})
        if best is None or sc < best[0]:
            best = (sc, cfg)
    if best is None:
        raise ConfigError("tune_tc_on_calibration: the grid is empty")
    bounds = {k: sorted(grid[k]) for k in keys
              if len(grid[k]) > 1 and not isinstance(grid[k][0], str)}
    for _ in range(max_extend):
        moved = False
        for k, vals in bounds.items():
            v = getattr(best[1], k)
            if v == vals[-1] and vals[-2] > 0:
                cand = v * v / vals[-2]
            elif v == vals[0] and v > 0:
                cand = v * v / vals[1]
            else:
                continue
            cfg = best[1].replace(**{k: cand})
            sc, rmses = score(cfg)
            table.append({**{kk: getattr(cfg, kk) for kk in keys}, "score_m": sc, "extended": k,
                          **rmses})
            bounds[k] = sorted([*vals, cand])
            if sc < best[0]:
                best = (sc, cfg)
                moved = True
        if not moved:
            break
    edge = [k for k, vals in bounds.items() if getattr(best[1], k) in (vals[0], vals[-1])
            and not (getattr(best[1], k) == 0 == vals[0])]
    return TcTuningResult(best[1], best[0], against, table, edge)


def tune_model_tc(session: Any, model: Any, grid: Mapping[str, Sequence[Any]] | None = None,
                  inputs: Any = None) -> TcTuningResult:
    """Tune the tightly-coupled EKF on one calibration session (:func:`tune_tc_on_calibration`,
    one configuration for both methods) and store it in ``model.config["ekf_tc"]`` (its summary in
    ``model.fit_stats["ekf_tc_tuning"]``), as :func:`pocketnav.fusion.tuning.tune_model_ekf` does
    for the loosely-coupled filters; read it back with ``TcEkfConfig.from_dict``."""
    res = tune_tc_on_calibration(session, model, grid, inputs=inputs)
    model.config["ekf_tc"] = res.config.to_dict()
    model.fit_stats["ekf_tc_tuning"] = res.to_dict()
    return res
