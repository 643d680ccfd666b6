"""Beyond the paper: the EKF with a PDR heading-bias state (methods ``ekf-phone-hb``, ``ekf-smart-hb``).

The paper's EKF (:mod:`pocketnav.fusion.ekf`) measures the heading directly with the PDR heading,
so the gyroscope's heading drift passes straight into the filter: WLS fixes pull the position back,
but the predicted motion keeps pointing the drifted way. Here the PDR heading is modelled as the true
heading plus a slowly varying bias ``b`` (the integrated residual gyro bias), which the position
fixes make observable through the motion model:

State ``s = [x_m, y_m, v_mps, psi_rad, b_rad]``::

    x+ = x + T v cos(psi),   y+ = y + T v sin(psi),   v+ = v,   psi+ = psi,   b+ = b
    P+ = F P F^T + Q T,      Q = diag(q_xy, q_xy, q_v, q_psi, q_bias)   (per second)

Measurement ``z = [x_wls, y_wls, v_pdr, psi_pdr]`` with::

    H = | 1 0 0 0 0 |
        | 0 1 0 0 0 |
        | 0 0 1 0 0 |
        | 0 0 0 1 1 |      (psi_pdr = psi + b)

position rows dropped without a fix, heading residual wrapped, Joseph-form update, NIS recorded, as
in the paper's filter. The noise values are the same :class:`~pocketnav.fusion.ekf.EkfConfig`
(plus ``q_bias_rad2ps`` and ``p0_bias_rad2``); the variant is tuned on the calibration walk
separately from the paper's filter. Streaming :class:`HeadingBiasEkf` and batch
:func:`run_ekf_hb` share the compiled kernels.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pocketnav.errors import InputError
from pocketnav.frames import wrap_angle
from pocketnav.fusion import _kernels as K
from pocketnav.fusion.config import EkfConfig
from pocketnav.fusion.ekf import EkfRun, StreamingFilter, batch, checked_batch, checked_measurement

FloatArray = NDArray[np.float64]


def q_per_s_hb(cfg: EkfConfig) -> FloatArray:
    """Process-noise intensities of the 5-state filter, per second:
    ``[q_xy, q_xy, q_v, q_psi, q_bias]``."""
    return np.array([cfg.q_xy_m2ps, cfg.q_xy_m2ps, cfg.q_v_m2ps3, cfg.q_psi_rad2ps, cfg.q_bias_rad2ps])


def _p0(cfg: EkfConfig) -> FloatArray:
    return np.diag(np.r_[cfg.p0_diag, cfg.p0_bias_rad2])


class HeadingBiasEkf(StreamingFilter):
    """Streaming 5-state EKF with a PDR heading bias (see the module docstring).

    Parameters
    ----------
    x0 : (4,) or (5,) array_like
        ``[x_m, y_m, v_mps, heading_rad]`` (bias 0) or with the bias ``b_rad`` appended.
    config : EkfConfig
    """

    def __init__(self, x0: ArrayLike, config: EkfConfig | None = None) -> None:
        self.config = EkfConfig() if config is None else config
        x = np.array(x0, dtype=float, copy=True).reshape(-1)
        if x.shape == (4,):
            x = np.r_[x, 0.0]
        if x.shape != (5,) or not np.all(np.isfinite(x)):
            raise InputError(f"HeadingBiasEkf.x0: expected 4 or 5 finite numbers, got {x0!r}")
        x[3] = wrap_angle(x[3])
        self.x = x
        self.P = _p0(self.config)
        self._q = q_per_s_hb(self.config)
        self._r = np.diag(self.config.r_diag)
        self.nis, self.dof = np.nan, 0

    def update(self, z: ArrayLike | None, R: ArrayLike | None = None,
               mask: ArrayLike | None = None) -> float:
        """Correct with ``z = [x_m, y_m, v_mps, heading_pdr_rad]`` (NaN = absent; None = nothing)."""
        if z is None:
            self.nis, self.dof = np.nan, 0
            return self.nis
        zz, m, RR = checked_measurement("HeadingBiasEkf.update", z, R, mask, self._r)
        e, d = K.update_hb(self.x, self.P, zz, RR, m)
        self.nis, self.dof = float(e), int(d)
        return self.nis


def run_ekf_hb(x0: ArrayLike, t0_s: float, t_s: ArrayLike, z: ArrayLike, R: ArrayLike,
               mask: ArrayLike, config: EkfConfig | None = None) -> EkfRun:
    """Batch heading-bias EKF (compiled loop of the streaming kernels). ``EkfRun.x`` is (n, 5),
    ``EkfRun.P`` (n, 5, 5); ``gated`` is all zero (no gating in this variant)."""
    cfg = EkfConfig() if config is None else config
    t, zz, RR, mm = checked_batch("run_ekf_hb", t0_s, t_s, z, R, mask)
    f = HeadingBiasEkf(x0, cfg)
    xs, Ps, nis, dof, gated, _, _, _ = batch(K.HEADING_BIAS, f.x, f.P, t0_s, t, zz, RR, mm, f._q)
    return EkfRun(t, xs, Ps, nis, dof, gated)
