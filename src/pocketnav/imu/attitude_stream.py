"""Streaming attitude UKF (:class:`AttitudeUkf`): push gyro and accelerometer samples one at a
time and read the state.

The model, the configuration and the batch driver are in :mod:`pocketnav.imu.attitude`; this class
runs the same compiled filter steps (:mod:`pocketnav.imu._ukf_kernels`) one sample at a time, so
pushing a recording sample by sample reproduces :func:`pocketnav.imu.attitude.estimate_attitude`
bit for bit (given the same ``x0``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from pocketnav.errors import ConfigError, InputError
from pocketnav.frames import wrap_angle
from pocketnav.imu import _ukf_kernels as _k
from pocketnav.imu.attitude import (
    AttitudeConfig,
    _check_state,
    _params,
    initial_state,
    merwe_weights,
)
from pocketnav.records import FloatArray, _positive_float

__all__ = ["AttitudeUkf"]


def _vec3(name: str, value: ArrayLike) -> FloatArray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected 3 numbers, got {type(value).__name__}") from None
    if a.shape != (3,):
        raise InputError(f"{name}: expected shape (3,), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name}: expected finite values, got {a.tolist()}")
    return a


class AttitudeUkf:
    """Streaming attitude UKF: push gyro and accelerometer samples, read the state.

    Parameters
    ----------
    config : AttitudeConfig
    x0 : (6,) float, optional
        Initial ``[roll, pitch, yaw, b_x, b_y, b_z]`` (rad, rad/s). Default: set by the first
        :meth:`push` (or :meth:`update`) from that accelerometer sample, see
        :func:`initial_state`.
    P0 : (6, 6) float, optional
        Initial covariance; default the diagonal of :func:`initial_state`.

    Notes
    -----
    :meth:`predict` and :meth:`update` are the two filter steps (the same compiled functions the
    batch :func:`estimate_attitude` loops over). :meth:`push` does what the batch driver does for
    one sample: predict with the mean of the previous and the current gyro sample over the time
    since the previous sample, then update; so pushing a recording sample by sample reproduces
    :func:`estimate_attitude` bit for bit (given the same ``x0``).

    Examples
    --------
    >>> ukf = AttitudeUkf(AttitudeConfig())
    >>> for t, f, om in zip(imu.t_s, imu.acc_b_mps2, imu.gyr_b_radps):  # doctest: +SKIP
    ...     nis = ukf.push(t, f, om)
    >>> ukf.pitch_rad  # doctest: +SKIP
    """

    def __init__(self, config: AttitudeConfig = AttitudeConfig(), x0: ArrayLike | None = None,
                 P0: ArrayLike | None = None):
        if not isinstance(config, AttitudeConfig):
            raise ConfigError(f"config: expected AttitudeConfig, got {type(config).__name__}")
        self.config = config
        self._prm = _params(config)
        self._wm, self._wc, _ = merwe_weights(_k.NX, config.alpha, config.beta, config.kappa)
        self._l = np.zeros((_k.NX, _k.NX))
        self._t = np.zeros((_k.NX, _k.NX))
        self._q = np.zeros((_k.NX, _k.NX))
        self._sig = np.zeros((_k.NS, _k.NX))
        self._sig_f = np.zeros((_k.NS, _k.NX))
        self._sig_h = np.zeros((_k.NS, 3))
        self._buf = np.zeros(64)
        self._still = np.zeros(1)
        self._last_t_s: float | None = None
        self._last_gyr: FloatArray | None = None
        self.n_jitter = 0
        """Number of steps whose covariance needed a diagonal jitter to factorise."""
        self.bias_learned = False
        """Whether the last :meth:`push` estimated the biases (phone still long enough)."""
        self.still_code = 0
        """Stillness of the last :meth:`push`: 0 moving, 1 still, 2 still long enough to learn
        the biases."""
        self._x: FloatArray | None
        self._P: FloatArray | None
        if x0 is None:
            if P0 is not None:
                raise ConfigError("P0 given without x0")
            self._x = None
            self._P = None
        else:
            if P0 is None:
                P0 = initial_state(np.array([0.0, 0.0, config.gravity_mps2]), config)[1]
            self._x, self._P = _check_state(x0, P0)

    # -- state ---------------------------------------------------------------------------------
    def _need_state(self) -> tuple[FloatArray, FloatArray]:
        if self._x is None or self._P is None:
            raise InputError("AttitudeUkf: no state yet; pass x0 or push/update an accelerometer sample first")
        return self._x, self._P

    @property
    def x(self) -> FloatArray:
        """State ``[roll, pitch, yaw, b_x, b_y, b_z]`` (rad, rad/s), a copy; angles unwrapped."""
        return self._need_state()[0].copy()

    @property
    def P(self) -> FloatArray:
        """Covariance (6, 6), a copy."""
        return self._need_state()[1].copy()

    @property
    def roll_rad(self) -> float:
        return float(wrap_angle(self._need_state()[0][0]))

    @property
    def pitch_rad(self) -> float:
        return float(wrap_angle(self._need_state()[0][1]))

    @property
    def yaw_rad(self) -> float:
        """Yaw wrapped to (-pi, pi]; :attr:`x` ``[2]`` holds it unwrapped."""
        return float(wrap_angle(self._need_state()[0][2]))

    @property
    def bias_radps(self) -> FloatArray:
        """Gyro bias estimate (3,), rad/s."""
        return self._need_state()[0][3:].copy()

    # -- filter steps --------------------------------------------------------------------------
    def predict(self, gyr_b_radps: ArrayLike, dt_s: float) -> None:
        """Time update over ``dt_s`` seconds with body rate ``gyr_b_radps`` (3,), rad/s."""
        x, P = self._need_state()
        om = _vec3("gyr_b_radps", gyr_b_radps)
        dt = _positive_float("dt_s", dt_s, "time step > 0 s")
        st = _k.ukf_predict(x, P, om, dt, self._prm, self._wm, self._wc, self._l, self._t,
                            self._sig, self._sig_f, self._q)
        self._count(st)

    def update(self, acc_b_mps2: ArrayLike, estimate_bias: bool = False,
               still: bool | None = None) -> float:
        """Measurement update from the specific force ``acc_b_mps2`` (3,), m/s^2.

        Initialises the state from this sample first if there is none. With
        ``bias_learning="still"`` (default config) this is the consider update: yaw is never
        corrected, the biases only with ``estimate_bias=True``, and ``still`` (default:
        ``estimate_bias``) selects the still-phone noise ``acc_noise_still_std`` instead of
        the walking R. The defaults assume a moving phone (the safe choice); :meth:`push`
        decides both flags itself from the stillness of the data. With
        ``bias_learning="always"`` both flags are ignored (plain UKF). Returns the normalised
        innovation squared ``y^T S^-1 y`` (3 degrees of freedom), NaN when the sample was not
        used (``|f| < min_specific_force_mps2``).
        """
        f = _vec3("acc_b_mps2", acc_b_mps2)
        if self._x is None:
            self._x, self._P = initial_state(f, self.config)
        x, P = self._need_state()
        nis = _k.ukf_update_consider(x, P, f, self._prm, self._wm, self._wc, self._l, self._t,
                                     self._sig, self._sig_h, self._buf, bool(estimate_bias),
                                     bool(estimate_bias if still is None else still))
        self._count(self._buf[63])
        return float(nis)

    def push(self, t_s: float, acc_b_mps2: ArrayLike, gyr_b_radps: ArrayLike) -> float:
        """One IMU sample: predict from the previous sample (mean rate, own dt), then update.

        The update estimates the biases only when ``config.bias_learning`` allows it for this
        sample (:attr:`bias_learned`). Returns the NIS of the update (see :meth:`update`).
        """
        t = float(t_s)
        om = _vec3("gyr_b_radps", gyr_b_radps)
        f = _vec3("acc_b_mps2", acc_b_mps2)
        if not math.isfinite(t):
            raise InputError(f"t_s: expected a finite time, got {t_s!r}")
        dt = 0.0
        om_mean = om
        if self._last_t_s is not None and self._last_gyr is not None:
            if not t > self._last_t_s:
                raise InputError(f"t_s: expected increasing times, got {t!r} after {self._last_t_s!r}")
            dt = t - self._last_t_s
            om_mean = 0.5 * (self._last_gyr + om)
        code = _k.stillness(self._still, om[0], om[1], om[2], f[0], f[1], f[2], dt, self._prm)
        if dt > 0.0:
            self.predict(om_mean, dt)
        nis = self.update(f, estimate_bias=code == 2, still=code >= 1)
        self.bias_learned = code == 2
        self.still_code = int(code)
        self._last_t_s = t
        self._last_gyr = om.copy()
        return nis

    def _count(self, status: float) -> None:
        if status != 0:
            self.n_jitter += 1
        if status < 0:
            raise InputError("AttitudeUkf: covariance is not finite / not positive definite "
                             "even with jitter (non-finite input or diverged filter)")
