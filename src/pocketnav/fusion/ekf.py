"""The paper's extended Kalman filter: PDR speed/heading + WLS position fixes.

Model (Correa et al. 2016, Section 5, "Filtering"; restated in ``SPEC.md`` "3. Filtering")
------------------------------------------------------------------------------------------
State ``s = [x_m, y_m, v_mps, psi_rad]`` (position in the floor frame ``n``, speed, heading from +x
counter-clockwise). Constant-velocity model in polar form over the actual time ``T`` (s) between
two epochs::

    x+ = x + T v cos(psi)        F = | 1 0 T cos(psi)  -T v sin(psi) |
    y+ = y + T v sin(psi)            | 0 1 T sin(psi)   T v cos(psi) |
    v+ = v                           | 0 0     1             0       |
    psi+ = psi                       | 0 0     0             1       |

    P+ = F P F^T + Q T

``Q`` is diagonal and given *per second* (a white-noise intensity: variance added per second of
prediction), so a 2 s gap gets twice the process noise of a 1 s epoch; this is our documented
choice (the paper's values were lost; it used a fixed ``T`` of one epoch, where both coincide up to
the unit).

Measurement ``z = [x_wls, y_wls, v_pdr, psi_pdr]`` with ``H = I`` (4 x 4); the rows of the position
are dropped in epochs without a WLS fix (fewer than three anchors, or a failed/degenerate fix), so
such an epoch updates speed and heading only. ``R`` is diagonal (the paper's fixed R; an adaptive
variant may put the WLS fix covariance into the position block, see
:class:`EkfConfig.adaptive_r`). The heading residual ``psi_pdr - psi`` is wrapped to (-pi, pi]
(:func:`pocketnav.frames.wrap_angle`) and the state heading is wrapped after each update.

Update (standard Kalman gain, Joseph form so ``P`` stays symmetric positive definite)::

    y = z - H s  (heading component wrapped)      S = H P H^T + R       K = P H^T S^-1
    s = s + K y        P = (I - K H) P (I - K H)^T + K R K^T            NIS = y^T S^-1 y

The normalised innovation squared (NIS) of every update is recorded with its degrees of freedom
(the number of measurement rows used), so filter consistency can be checked (``NIS ~ chi2(dof)``
when ``Q`` and ``R`` are right).

Two equivalent drivers share the same compiled kernels (:func:`_predict_kernel`,
:func:`_update_kernel`): the streaming :class:`Ekf` (``predict(T_s)`` / ``update(z, R, mask)``,
``update(None)`` for "no measurement") and the batch :func:`run_ekf` (a compiled loop over epochs);
a test proves them identical.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any, Self

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import ConfigError, InputError
from pocketnav.frames import wrap_angle

FloatArray = NDArray[np.float64]

STATE_NAMES = ("x_m", "y_m", "v_mps", "heading_rad")
"""Names of the four state / measurement components, in order."""


class ConfigDict:
    """Dict round trip of a frozen configuration dataclass: ``to_dict``, ``from_dict`` (unknown
    keys refused with a :class:`ConfigError` naming them) and ``replace``. Shared by the filters'
    configurations."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Self:
        known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        unknown = set(d) - known
        if unknown:
            raise ConfigError(f"{cls.__name__}: unknown key(s) {sorted(unknown)}; expected "
                              f"{sorted(known)}")
        return cls(**d)

    def replace(self, **kw: Any) -> Self:
        d = self.to_dict()
        d.update(kw)
        return type(self).from_dict(d)


@dataclass(frozen=True)
class EkfConfig(ConfigDict):
    """Noise configuration of the EKF (all diagonal; the paper's values were not recoverable).

    Defaults were chosen by the grid search of :func:`pocketnav.fusion.tuning.tune_on_calibration`
    on the simulated replica's *calibration* walk only (never on the evaluation paths); see
    ``docs/fusion.md`` for the grid, the score and the command.

    Attributes
    ----------
    q_xy_m2ps : float
        Process noise of x and of y, m^2 per second of prediction (model error of the
        constant-velocity motion: turns, speed changes between epochs).
    q_v_m2ps3 : float
        Process noise of the speed, (m/s)^2 per second.
    q_psi_rad2ps : float
        Process noise of the heading, rad^2 per second.
    r_xy_m2 : float
        Variance of each WLS position coordinate, m^2 (the paper's fixed R; the same for every
        method and path).
    r_v_m2ps2 : float
        Variance of the PDR speed, (m/s)^2.
    r_psi_rad2 : float
        Variance of the PDR heading, rad^2.
    p0_xy_m2, p0_v_m2ps2, p0_psi_rad2 : float
        Initial state variances around the start pose (position, speed, heading).
    adaptive_r : bool
        Beyond the paper: use the WLS fix covariance (``Trajectory.cov_m2``) for the position block
        of ``R``, floored at ``r_xy_min_m2`` and capped at ``r_xy_max_m2`` per axis. False (the
        paper's fixed R) by default.
    r_xy_min_m2, r_xy_max_m2 : float
        Floor and cap of the adaptive position variance, m^2.
    gate_nis : float
        Beyond the paper: reject the position rows of an update whose position-only NIS exceeds
        this value (0 disables gating, the paper's behaviour and the default).
    q_bias_rad2ps, p0_bias_rad2 : float
        Beyond the paper, used only by the heading-bias variant (:mod:`pocketnav.fusion.ekf_hb`):
        random-walk intensity of the PDR heading bias, rad^2/s, and its initial variance, rad^2.
    """

    q_xy_m2ps: float = 0.05
    q_v_m2ps3: float = 0.05
    q_psi_rad2ps: float = 0.01
    r_xy_m2: float = 9.0
    r_v_m2ps2: float = 0.04
    r_psi_rad2: float = 0.01
    p0_xy_m2: float = 1.0
    p0_v_m2ps2: float = 0.25
    p0_psi_rad2: float = 0.04
    adaptive_r: bool = False
    r_xy_min_m2: float = 1.0
    r_xy_max_m2: float = 400.0
    gate_nis: float = 0.0
    q_bias_rad2ps: float = 1e-4
    p0_bias_rad2: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "adaptive_r":
                if not isinstance(v, bool):
                    raise ConfigError(f"EkfConfig.adaptive_r: expected true/false, got {v!r}")
                continue
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise ConfigError(f"EkfConfig.{f.name}: expected a number, got {v!r}") from None
            if not np.isfinite(fv) or fv < 0 or (fv == 0 and f.name.startswith(("r_", "p0_"))):
                raise ConfigError(f"EkfConfig.{f.name}: expected a finite positive number, got {v!r}")
        if self.r_xy_min_m2 > self.r_xy_max_m2:
            raise ConfigError("EkfConfig: r_xy_min_m2 must not exceed r_xy_max_m2")

    @property
    def q_per_s(self) -> FloatArray:
        """(4,) diagonal of Q per second."""
        return np.array([self.q_xy_m2ps, self.q_xy_m2ps, self.q_v_m2ps3, self.q_psi_rad2ps])

    @property
    def r_diag(self) -> FloatArray:
        """(4,) diagonal of the fixed R."""
        return np.array([self.r_xy_m2, self.r_xy_m2, self.r_v_m2ps2, self.r_psi_rad2])

    @property
    def p0_diag(self) -> FloatArray:
        """(4,) diagonal of the initial covariance."""
        return np.array([self.p0_xy_m2, self.p0_xy_m2, self.p0_v_m2ps2, self.p0_psi_rad2])


# ------------------------------------------------------------------------------ compiled kernels


@njit(cache=True)
def _wrap(a: float) -> float:
    # same formula as pocketnav.frames.wrap_angle: (-pi, pi]
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


@njit(cache=True)
def _cv_jacobian(x: FloatArray, T_s: float) -> FloatArray:
    """Jacobian ``F`` of the polar constant-velocity model at ``x`` over ``T_s`` (states beyond the
    first four: identity rows)."""
    n = x.shape[0]
    v = x[2]
    c = np.cos(x[3])
    s = np.sin(x[3])
    F = np.eye(n)
    F[0, 2] = T_s * c
    F[0, 3] = -T_s * v * s
    F[1, 2] = T_s * s
    F[1, 3] = T_s * v * c
    return F


@njit(cache=True)
def _predict_kernel(x: FloatArray, P: FloatArray, T_s: float, q_per_s: FloatArray) -> None:
    """In place: polar constant-velocity prediction over ``T_s`` (see module docstring).

    States beyond the first four (the heading-bias variant's bias) are constant (random walk)."""
    n = x.shape[0]
    v = x[2]
    c = np.cos(x[3])
    s = np.sin(x[3])
    F = _cv_jacobian(x, T_s)
    x[0] = x[0] + T_s * v * c
    x[1] = x[1] + T_s * v * s
    Pn = F @ P @ F.T
    for i in range(n):
        Pn[i, i] += q_per_s[i] * T_s
    # keep exactly symmetric
    for i in range(n):
        for j in range(n):
            P[i, j] = 0.5 * (Pn[i, j] + Pn[j, i])


@njit(cache=True)
def _update_kernel(
    x: FloatArray, P: FloatArray, z: FloatArray, R: FloatArray, mask: NDArray[np.bool_],
    gate_nis: float,
) -> tuple[float, int, int]:
    """In place: Kalman update with H = I restricted to the rows in ``mask``.

    Returns ``(nis, dof, gated)``; ``dof = 0`` (and ``nis = nan``) when no row is used;
    ``gated = 1`` when the position rows were rejected by the NIS gate.
    """
    gated = 0
    if gate_nis > 0.0 and mask[0] and mask[1]:
        # position-only innovation test
        dx = z[0] - x[0]
        dy = z[1] - x[1]
        s00 = P[0, 0] + R[0, 0]
        s01 = P[0, 1] + R[0, 1]
        s11 = P[1, 1] + R[1, 1]
        det = s00 * s11 - s01 * s01
        d2 = (s11 * dx * dx - 2.0 * s01 * dx * dy + s00 * dy * dy) / det
        if d2 > gate_nis:
            mask = mask.copy()
            mask[0] = False
            mask[1] = False
            gated = 1
    m = 0
    for i in range(4):
        if mask[i]:
            m += 1
    if m == 0:
        return np.nan, 0, gated
    idx = np.empty(m, dtype=np.int64)
    k = 0
    for i in range(4):
        if mask[i]:
            idx[k] = i
            k += 1
    H = np.zeros((m, 4))
    y = np.empty(m)
    Rm = np.empty((m, m))
    for a in range(m):
        H[a, idx[a]] = 1.0
        r = z[idx[a]] - x[idx[a]]
        if idx[a] == 3:
            r = _wrap(r)
        y[a] = r
        for b in range(m):
            Rm[a, b] = R[idx[a], idx[b]]
    nis = _joseph_correct(x, P, H, y, Rm)
    x[3] = _wrap(x[3])
    return nis, m, gated


@njit(cache=True)
def _joseph_correct(x: FloatArray, P: FloatArray, H: FloatArray, y: FloatArray,
                    Rm: FloatArray) -> float:
    """In place: ``x += K y``, ``P = (I - K H) P (I - K H)^T + K R K^T`` (symmetrised), with
    ``K = P H^T S^-1``, ``S = H P H^T + R``; returns the NIS ``y^T S^-1 y``. Shared by both EKFs
    (the caller wraps its angle states afterwards)."""
    n = x.shape[0]
    PHT = P @ H.T
    S = H @ PHT + Rm
    SI = np.linalg.inv(S)
    K = PHT @ SI
    xn = x + K @ y
    IKH = np.eye(n) - K @ H
    Pn = IKH @ P @ IKH.T + K @ Rm @ K.T
    for i in range(n):
        x[i] = xn[i]
    for i in range(n):
        for j in range(n):
            P[i, j] = 0.5 * (Pn[i, j] + Pn[j, i])
    nis = 0.0
    Sy = SI @ y
    for a in range(y.shape[0]):
        nis += y[a] * Sy[a]
    return nis


@njit(cache=True)
def _run_kernel(
    x0: FloatArray, P0: FloatArray, t0_s: float, t_s: FloatArray, z: FloatArray, R: FloatArray,
    mask: NDArray[np.bool_], q_per_s: FloatArray, gate_nis: float,
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64], NDArray[np.int64]]:
    n = t_s.shape[0]
    xs = np.empty((n, 4))
    Ps = np.empty((n, 4, 4))
    nis = np.empty(n)
    dof = np.empty(n, dtype=np.int64)
    gated = np.empty(n, dtype=np.int64)
    x = x0.copy()
    P = P0.copy()
    t_prev = t0_s
    for k in range(n):
        T = t_s[k] - t_prev
        if T > 0.0:
            _predict_kernel(x, P, T, q_per_s)
        t_prev = t_s[k]
        e, d, g = _update_kernel(x, P, z[k], R[k], mask[k], gate_nis)
        nis[k] = e
        dof[k] = d
        gated[k] = g
        xs[k] = x
        Ps[k] = P
    return xs, Ps, nis, dof, gated


# ------------------------------------------------------------------------------ streaming filter


def checked_measurement(where: str, z: ArrayLike, R: ArrayLike | None, mask: ArrayLike | None,
                        r_default: FloatArray) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """Validate one streaming update's inputs: ``z`` (4,), optional ``R`` (4, 4) (default
    ``r_default``) and ``mask`` (4,) (default: the finite entries of ``z``; NaN entries are always
    absent). Returns ``z`` with absent rows zeroed, the mask and a contiguous ``R``."""
    zz = np.array(z, dtype=float).reshape(-1)
    if zz.shape != (4,):
        raise InputError(f"{where}: z must have 4 entries, got shape {zz.shape}")
    m = np.isfinite(zz)
    if mask is not None:
        given = np.asarray(mask, dtype=bool).reshape(-1)
        if given.shape != (4,):
            raise InputError(f"{where}: mask must have 4 entries, got shape {given.shape}")
        m &= given
    RR = r_default if R is None else np.array(R, dtype=float)
    if RR.shape != (4, 4):
        raise InputError(f"{where}: R must be (4, 4), got shape {RR.shape}")
    return np.where(m, zz, 0.0), m, np.ascontiguousarray(RR)


class StreamingFilter:
    """What the streaming filters share (:class:`Ekf`, the heading-bias and the tightly-coupled
    EKF): the checked :meth:`predict` over the polar constant-velocity model and :meth:`state`.
    A subclass sets ``x``, ``P`` and ``_q`` (process noise per second) and may override
    :meth:`_propagate` (the tightly-coupled filter does, for its range-bias states)."""

    x: FloatArray
    P: FloatArray
    _q: FloatArray

    def predict(self, T_s: float) -> None:
        """Propagate the state over ``T_s`` seconds (``T_s >= 0``; 0 is a no-op)."""
        T = float(T_s)
        if not np.isfinite(T) or T < 0:
            raise InputError(f"{type(self).__name__}.predict: T_s must be a finite non-negative "
                             f"time, got {T_s!r}")
        if T > 0:
            self._propagate(T)

    def _propagate(self, T_s: float) -> None:
        _predict_kernel(self.x, self.P, T_s, self._q)

    def state(self) -> tuple[FloatArray, FloatArray]:
        """Copies of ``(x, P)``."""
        return self.x.copy(), self.P.copy()


class Ekf(StreamingFilter):
    """Streaming EKF (see the module docstring for the model).

    Parameters
    ----------
    x0 : (4,) array_like
        Initial state ``[x_m, y_m, v_mps, heading_rad]``.
    config : EkfConfig
        Noise configuration.
    P0 : (4, 4) array_like, optional
        Initial covariance; default ``diag(config.p0_diag)``.

    Attributes
    ----------
    x : (4,) ndarray
        Current state (a copy is returned by :meth:`state`).
    P : (4, 4) ndarray
        Current covariance.
    nis : float
        NIS of the last update (nan when it used no row).
    dof : int
        Rows used by the last update.
    """

    def __init__(self, x0: ArrayLike, config: EkfConfig | None = None,
                 P0: ArrayLike | None = None) -> None:
        self.config = EkfConfig() if config is None else config
        x = np.array(x0, dtype=float, copy=True).reshape(-1)
        if x.shape != (4,) or not np.all(np.isfinite(x)):
            raise InputError(f"Ekf.x0: expected 4 finite numbers [x_m, y_m, v_mps, heading_rad], got {x0!r}")
        x[3] = wrap_angle(x[3])
        self.x = x
        if P0 is None:
            self.P = np.diag(self.config.p0_diag)
        else:
            P = np.array(P0, dtype=float, copy=True)
            if P.shape != (4, 4) or not np.all(np.isfinite(P)):
                raise InputError(f"Ekf.P0: expected a finite (4, 4) matrix, got shape {P.shape}")
            self.P = P
        self._q = self.config.q_per_s
        self._r = np.diag(self.config.r_diag)
        self.nis = np.nan
        self.dof = 0
        self.gated = False

    def update(self, z: ArrayLike | None, R: ArrayLike | None = None,
               mask: ArrayLike | None = None) -> float:
        """Correct with ``z = [x_m, y_m, v_mps, heading_rad]``.

        Parameters
        ----------
        z : (4,) array_like or None
            The measurement; None means "no measurement" (the state is unchanged). NaN entries
            are treated as absent rows.
        R : (4, 4) array_like, optional
            Measurement covariance for this update; default the configured fixed ``R``.
        mask : (4,) bool, optional
            Which rows to use (default: the finite entries of ``z``).

        Returns
        -------
        float
            The update's NIS (nan when no row was used).
        """
        if z is None:
            self.nis, self.dof, self.gated = np.nan, 0, False
            return self.nis
        zz, m, RR = checked_measurement("Ekf.update", z, R, mask, self._r)
        e, d, g = _update_kernel(self.x, self.P, zz, RR, m, float(self.config.gate_nis))
        self.nis, self.dof, self.gated = float(e), int(d), bool(g)
        return self.nis

# ------------------------------------------------------------------------------ batch runner


@dataclass(frozen=True, eq=False)
class EkfRun:
    """Result of :func:`run_ekf`, one row per epoch.

    Attributes
    ----------
    t_s : (n,) float
        Epoch times, s.
    x : (n, 4) float
        Posterior state ``[x_m, y_m, v_mps, heading_rad]`` after each epoch's update.
    P : (n, 4, 4) float
        Posterior covariance.
    nis : (n,) float
        NIS of each update (nan when no row was used).
    dof : (n,) int
        Measurement rows used (4 with a fix, 2 without, 0 with nothing).
    gated : (n,) int
        1 where the position rows were rejected by the (optional) NIS gate.
    """

    t_s: FloatArray
    x: FloatArray
    P: FloatArray
    nis: FloatArray
    dof: NDArray[np.int64]
    gated: NDArray[np.int64]


def measurement_arrays(
    fix_xy_m: ArrayLike, v_mps: ArrayLike, heading_rad: ArrayLike, config: EkfConfig,
    fix_cov_m2: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """Stack per-epoch measurements into ``(z (n, 4), R (n, 4, 4), mask (n, 4))``.

    Parameters
    ----------
    fix_xy_m : (n, 2) float
        WLS fixes, NaN rows where there is no fix.
    v_mps, heading_rad : (n,) float
        PDR speed and heading per epoch (NaN = absent).
    config : EkfConfig
        Gives the fixed R (and, with ``adaptive_r``, the floor/cap of the fix covariance).
    fix_cov_m2 : (n, 2, 2) float, optional
        WLS fix covariance, used only when ``config.adaptive_r``.
    """
    xy = np.asarray(fix_xy_m, dtype=float)
    v = np.asarray(v_mps, dtype=float).reshape(-1)
    h = np.asarray(heading_rad, dtype=float).reshape(-1)
    n = len(v)
    if xy.shape != (n, 2) or h.shape != (n,):
        raise InputError(f"EKF measurements: expected fixes (n, 2) and speed/heading (n,), got "
                         f"{xy.shape}, {v.shape}, {h.shape}")
    z = np.column_stack([xy, v, h])
    mask = np.isfinite(z)
    mask[:, 0] &= mask[:, 1]
    mask[:, 1] &= mask[:, 0]
    z = np.where(mask, z, 0.0)
    R = np.broadcast_to(np.diag(config.r_diag), (n, 4, 4)).copy()
    if config.adaptive_r and fix_cov_m2 is not None:
        c = np.asarray(fix_cov_m2, dtype=float)
        if c.shape != (n, 2, 2):
            raise InputError(f"EKF measurements: fix covariance must be ({n}, 2, 2), got {c.shape}")
        ok = np.all(np.isfinite(c.reshape(n, 4)), axis=1) & mask[:, 0]
        var = np.clip(np.stack([c[:, 0, 0], c[:, 1, 1]], axis=1), config.r_xy_min_m2, config.r_xy_max_m2)
        R[ok, 0, 0] = var[ok, 0]
        R[ok, 1, 1] = var[ok, 1]
    return np.ascontiguousarray(z), R, mask


def run_ekf(
    x0: ArrayLike, t0_s: float, t_s: ArrayLike, z: ArrayLike, R: ArrayLike, mask: ArrayLike,
    config: EkfConfig | None = None, P0: ArrayLike | None = None,
) -> EkfRun:
    """Batch EKF over epochs: for each epoch ``k``, ``predict(t_s[k] - t_prev)`` then ``update``.

    The same computation as a loop of :meth:`Ekf.predict` / :meth:`Ekf.update` (same compiled
    kernels), starting from ``x0`` at time ``t0_s``.

    Parameters
    ----------
    x0 : (4,) float
        Initial state at ``t0_s``.
    t0_s : float
        Time of the initial state, s.
    t_s : (n,) float
        Epoch times, s, non-decreasing, ``>= t0_s``.
    z : (n, 4) float
        Measurements (values under a False mask are ignored).
    R : (n, 4, 4) float
        Measurement covariance per epoch.
    mask : (n, 4) bool
        Rows used per epoch.
    """
    cfg = EkfConfig() if config is None else config
    t = np.ascontiguousarray(np.asarray(t_s, dtype=float).reshape(-1))
    n = len(t)
    zz = np.ascontiguousarray(np.asarray(z, dtype=float))
    RR = np.ascontiguousarray(np.asarray(R, dtype=float))
    mm = np.ascontiguousarray(np.asarray(mask, dtype=bool))
    if zz.shape != (n, 4) or RR.shape != (n, 4, 4) or mm.shape != (n, 4):
        raise InputError(f"run_ekf: expected z (n, 4), R (n, 4, 4), mask (n, 4) with n={n}, got "
                         f"{zz.shape}, {RR.shape}, {mm.shape}")
    if n and (np.any(np.diff(t) < 0) or t[0] < t0_s or not np.all(np.isfinite(t))):
        raise InputError("run_ekf: epoch times must be finite, non-decreasing and >= t0_s")
    zz = np.where(mm, zz, 0.0)
    filt = Ekf(x0, cfg, P0)
    xs, Ps, nis, dof, gated = _run_kernel(filt.x, filt.P, float(t0_s), t, zz, RR, mm, cfg.q_per_s,
                                          float(cfg.gate_nis))
    return EkfRun(t, xs, Ps, nis, dof, gated)
