"""A synthetic walk for the fusion tests: square-ish path, drifting PDR heading, 3 m WLS fixes."""

from __future__ import annotations

import numpy as np

from pocketnav.frames import wrap_angle
from pocketnav.fusion.methods import FusionInputs
from pocketnav.records import Trajectory


def _inputs(seed: int = 3, n: int = 600):
    """A square-ish walk; PDR heading drifts 0.01 deg/s (0.6 deg/min); WLS fixes with 3 m noise in 55 % epochs."""
    rng = np.random.default_rng(seed)
    t = np.arange(1.0, n + 1.0)
    psi = np.where((t // 60) % 2 == 0, 0.0, np.pi / 2) + 0.0
    psi = wrap_angle(np.cumsum(np.where(np.diff(np.r_[0.0, psi]) != 0, 0, 0)) + psi)
    v = np.full(n, 1.2)
    xy = np.cumsum(np.column_stack([v * np.cos(psi), v * np.sin(psi)]), axis=0)
    drift = np.deg2rad(0.01) * t
    h_pdr = wrap_angle(psi + drift + rng.normal(0, 0.02, n))
    v_pdr = v + rng.normal(0, 0.05, n)
    imu_xy = np.cumsum(np.column_stack([v_pdr * np.cos(h_pdr), v_pdr * np.sin(h_pdr)]), axis=0)
    fix = xy + rng.normal(0, 3.0, (n, 2))
    fix[rng.random(n) > 0.55] = np.nan
    fx = Trajectory(t, fix[:, 0], fix[:, 1], "wls-smart", cov_m2=np.broadcast_to(9 * np.eye(2), (n, 2, 2)),
                    extra={"n_anchors": np.where(np.isfinite(fix[:, 0]), 3.0, 1.0)})
    inp = FusionInputs(t0_s=0.0, t_s=t, start_pose=(0.0, 0.0, 0.0), imu=object(), imu_xy_m=imu_xy,
                       v_mps=v_pdr, heading_rad=h_pdr, fixes={"wls-smart": fx, "wls-phone": fx})
    return inp, xy
