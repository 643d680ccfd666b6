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
:func:`_update_kernel`): the streaming :class:`Ekf` (``predict(dt_s)`` / ``update(z, R, mask)``,
``update(None)`` for "no measurement") and the batch :func:`run_ekf` (a compiled loop over epochs);
a test proves them identical.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import InputError
from pocketnav.frames import wrap_angle
from pocketnav.fusion import _kernels as K
from pocketnav.fusion.config import EkfConfig

FloatArray = NDArray[np.float64]

STATE_NAMES = ("x_m", "y_m", "v_mps", "heading_rad")
"""Names of the four state / measurement components, in order."""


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

    def predict(self, dt_s: float) -> None:
        """Propagate the state over ``dt_s`` seconds (``dt_s >= 0``; 0 is a no-op)."""
        T = float(dt_s)
        if not np.isfinite(T) or T < 0:
            raise InputError(f"{type(self).__name__}.predict: dt_s must be a finite non-negative "
                             f"time, got {dt_s!r}")
        if T > 0:
            self._propagate(T)

    def _propagate(self, dt_s: float) -> None:
        K.predict(self.x, self.P, dt_s, self._q)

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
        e, d, g = K.update_paper(self.x, self.P, zz, RR, m, float(self.config.gate_chi2))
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
    t, zz, RR, mm = checked_batch("run_ekf", t0_s, t_s, z, R, mask)
    filt = Ekf(x0, cfg, P0)
    xs, Ps, nis, dof, gated, _, _, _ = batch(K.PAPER, filt.x, filt.P, t0_s, t, zz, RR, mm, cfg.q_per_s,
                                             gate_fix=float(cfg.gate_chi2))
    return EkfRun(t, xs, Ps, nis, dof, gated)


def checked_batch(where: str, t0_s: float, t_s: ArrayLike, z: ArrayLike, R: ArrayLike,
                  mask: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.bool_]]:
    """Validate a loosely-coupled batch run's inputs: epoch times (n,) finite, non-decreasing and
    ``>= t0_s``; ``z`` (n, 4), ``R`` (n, 4, 4), ``mask`` (n, 4). Returns them contiguous, with the
    values under a False mask zeroed."""
    t = np.ascontiguousarray(np.asarray(t_s, dtype=float).reshape(-1))
    n = len(t)
    zz = np.ascontiguousarray(np.asarray(z, dtype=float))
    RR = np.ascontiguousarray(np.asarray(R, dtype=float))
    mm = np.ascontiguousarray(np.asarray(mask, dtype=bool))
    if zz.shape != (n, 4) or RR.shape != (n, 4, 4) or mm.shape != (n, 4):
        raise InputError(f"{where}: expected z (n, 4), R (n, 4, 4), mask (n, 4) with n={n}, got "
                         f"{zz.shape}, {RR.shape}, {mm.shape}")
    if n and (np.any(np.diff(t) < 0) or t[0] < t0_s or not np.all(np.isfinite(t))):
        raise InputError(f"{where}: epoch times must be finite, non-decreasing and >= t0_s")
    return t, np.where(mm, zz, 0.0), RR, mm


_NO_RANGES = (np.zeros((0, 2)), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))
"""The empty range arrays (anchor_xy, anchor, d, sigma) of a loosely-coupled batch run."""


def batch(mode: int, x0: FloatArray, P0: FloatArray, t0_s: float, t_s: FloatArray, z: FloatArray,
          R: FloatArray, mask: NDArray[np.bool_] | None, q_per_s: FloatArray,
          ranges: tuple[Any, ...] | None = None, **par: float) -> tuple[Any, ...]:
    """Run the compiled batch loop (:func:`pocketnav.fusion._kernels.run_batch`) of the
    filter ``mode`` (checked inputs; ``par`` by name: ``gate_fix``, ``range_k``, ``range_r0_m2``,
    ``gate_chi2``, ``huber_c``, ``nearest``, ``min_dist_m``, ``r_v``, ``r_psi``, ``inv_tau``,
    ``var_b``; absent ones are 0). ``ranges`` = ``(offsets, anchor_xy, anchor, d, sigma)`` for the
    tightly-coupled filters."""
    names = ("gate_fix", "range_k", "range_r0_m2", "gate_chi2", "huber_c", "nearest", "min_dist_m",
             "r_v", "r_psi", "inv_tau", "var_b")
    unknown = set(par) - set(names)
    if unknown:
        raise InputError(f"batch: unknown parameter(s) {sorted(unknown)}")
    pv = np.array([float(par.get(k, 0.0)) for k in names])
    n = len(t_s)
    if ranges is None:
        o = np.zeros(n + 1, dtype=np.int64)  # no range in any epoch
        a, ai, d, s = _NO_RANGES
    else:
        o, a, ai, d, s = ranges
    mm = np.zeros((n, 4), dtype=np.bool_) if mask is None else mask
    return K.LOOPS[mode](x0, P0, float(t0_s), t_s, z, R, mm, q_per_s, pv, o, a, ai, d, s)
