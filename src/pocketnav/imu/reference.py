"""The attitude UKF written on filterpy's ``UnscentedKalmanFilter``: the reference our compiled
filter is checked against (tests) and timed against (benchmarks). filterpy is a development
dependency (the ``dev`` extra), imported only when the reference runs.

Same model as :mod:`pocketnav.imu.attitude`: ZYX Euler angles + AR(1) gyro biases, midpoint
integration of the bias-corrected rates with sub-steps, gravity-direction measurement with the
adaptive accelerometer noise, Merwe scaled sigma points.
"""

from __future__ import annotations

import math

import numpy as np

from pocketnav.imu.attitude import AttitudeConfig
from pocketnav.records import ImuLog


def run_filterpy_attitude(imu: ImuLog, cfg: AttitudeConfig, x0: np.ndarray, P0: np.ndarray,
                          n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The attitude model written again in plain numpy and run by filterpy's UKF on the first ``n``
    samples of ``imu``: returns the states (n, 6), covariances (n, 6, 6), NIS (n,) and whether the
    biases were learned (n,). With ``bias_learning != "always"`` the consider update is applied on
    top of filterpy's gain (yaw never corrected, biases only while still), as in
    :class:`pocketnav.imu.attitude_stream.AttitudeUkf`."""
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    def euler_rates(phi, th, p, q, r):
        a = q * np.sin(phi) + r * np.cos(phi)
        return np.array([p + a * np.tan(th), q * np.cos(phi) - r * np.sin(phi), a / np.cos(th)])

    def fx(x, dt, om):
        dt_rot = min(dt, cfg.gap_threshold_s)
        nsub = max(1, math.ceil(dt_rot / cfg.max_substep_s))
        h = dt_rot / nsub
        p, q, r = om - x[3:]
        ang = x[:3].copy()
        for _ in range(nsub):
            k1 = euler_rates(ang[0], ang[1], p, q, r)
            mid = ang + 0.5 * h * k1
            ang = ang + h * euler_rates(mid[0], mid[1], p, q, r)
        return np.concatenate([ang, math.exp(-dt / cfg.bias_tau_s) * x[3:]])

    def hx(x):
        return np.array([-np.sin(x[1]), np.sin(x[0]) * np.cos(x[1]), np.cos(x[0]) * np.cos(x[1])])

    def q_of(x, dt):
        sp, cp, tt, ct = np.sin(x[0]), np.cos(x[0]), np.tan(x[1]), np.cos(x[1])
        e = np.array([[1, sp * tt, cp * tt], [0, cp, -sp], [0, sp / ct, cp / ct]])
        q = np.zeros((6, 6))
        g = cfg.gyro_noise_radps_rthz ** 2 * min(dt, cfg.gap_threshold_s)
        if dt > cfg.gap_threshold_s:
            g += min((cfg.gap_rate_std_radps * (dt - cfg.gap_threshold_s)) ** 2, cfg.gap_max_std_rad ** 2)
        q[:3, :3] = g * e @ e.T
        q[3:, 3:] = cfg.bias_std_radps ** 2 * (1 - math.exp(-2 * dt / cfg.bias_tau_s)) * np.eye(3)
        return q

    pts = MerweScaledSigmaPoints(6, alpha=cfg.alpha, beta=cfg.beta, kappa=cfg.kappa)
    ukf = UnscentedKalmanFilter(dim_x=6, dim_z=3, dt=0.01, hx=hx, fx=fx, points=pts)
    ukf.x = x0.copy()
    ukf.P = P0.copy()
    if imu.gyr_b_radps is None:
        raise ValueError("the filterpy reference needs a gyroscope")
    t, acc, gyr = imu.t_s, imu.acc_b_mps2, imu.gyr_b_radps
    g0 = cfg.gravity_mps2
    xs, ps, nis, learned = [], [], [], []
    still_s = 0.0
    for k in range(n):
        dt = t[k] - t[k - 1] if k else 0.0
        nf = float(np.linalg.norm(acc[k]))
        still = np.linalg.norm(gyr[k]) <= cfg.still_rate_radps and abs(nf - g0) / g0 <= cfg.still_acc_rel
        still_s = still_s + dt if still else 0.0
        learn = cfg.bias_learning == "always" or (still and still_s >= cfg.still_min_s)
        if k == 0:
            ukf.sigmas_f = pts.sigma_points(ukf.x, ukf.P)
        else:
            ukf.Q = q_of(ukf.x, dt)
            ukf.predict(dt=dt, om=0.5 * (gyr[k - 1] + gyr[k]))
        r = cfg.acc_noise_std ** 2 * (1 + cfg.acc_noise_gain * ((nf - g0) / g0) ** 2)
        if still and cfg.bias_learning == "still":
            r = cfg.acc_noise_still_std ** 2
        x_prior, p_prior = ukf.x.copy(), ukf.P.copy()
        ukf.update(acc[k] / nf, R=r * np.eye(3))
        if cfg.bias_learning != "always":
            # Schmidt ("consider") update on top of filterpy's gain: yaw never, biases only if still
            gain = ukf.K.copy()
            gain[2] = 0.0
            if not learn:
                gain[3:] = 0.0
            pxz = ukf.K @ ukf.S
            ukf.x = x_prior + gain @ ukf.y
            ukf.P = p_prior - gain @ pxz.T - pxz @ gain.T + gain @ ukf.S @ gain.T
        xs.append(ukf.x.copy())
        ps.append(ukf.P.copy())
        nis.append(float(ukf.y @ ukf.SI @ ukf.y))
        learned.append(learn)
    return np.array(xs), np.array(ps), np.array(nis), np.array(learned)
