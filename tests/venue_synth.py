"""A simulated surveyed venue for the venue tests: hand-held walks with landmarks at every corner,
the phone's yaw, a barometer and WiFi from transmitters at known positions on two floors.

Known quantities the venue build must recover: ``K_TRUE`` (Weinberg constant), ``C_TRUE`` (heading
offset), ``DOM_TRUE`` (the corridors' direction), ``LEVEL_HPA`` (pressure per floor), the
transmitters' positions and floors (``TX``).
"""

from __future__ import annotations

import numpy as np

from pocketnav.records import ImuLog, Landmarks, Orientation, Pressure, WifiScans
from pocketnav.session import Session, new_meta

K_TRUE = 0.45
C_TRUE = np.radians(86.0)
DOM_TRUE = np.radians(20.0)
LEVEL_HPA = {0: 0.0, -1: 0.45}
STEP_HZ = 1.8
STEP_LEN_M = 0.7
FS = 50.0
TX = {  # id -> (x, y, floor)
    "a": (0.0, 0.0, 0), "b": (30.0, 0.0, 0), "c": (30.0, 20.0, 0), "d": (0.0, 20.0, 0),
    "e": (15.0, 10.0, 0), "f": (0.0, 0.0, -1), "g": (30.0, 20.0, -1), "h": (15.0, -5.0, -1),
}


def rot(xy: np.ndarray) -> np.ndarray:
    c, s = np.cos(DOM_TRUE), np.sin(DOM_TRUE)
    return xy @ np.array([[c, s], [-s, c]])


ROUTES = {
    "loop": (0, np.array([[0, 0], [30, 0], [30, 20], [0, 20], [0, 0]], float)),
    "ell": (0, np.array([[0, 0], [30, 0], [30, 20], [30, 0], [0, 0]], float)),
    "base": (-1, np.array([[0, 0], [30, 0], [30, 20], [0, 20]], float)),
    "zig": (0, np.array([[0, 20], [0, 0], [30, 0], [0, 0], [0, 20]], float)),
}


def walk(route: str, seed: int, yaw_noise_deg: float = 3.0, rss_noise_db: float = 3.0,
         step_len_m: float = STEP_LEN_M, device: str | None = None,
         attitude: bool = False) -> Session:
    """One repetition of a route (module docstring); ``seed`` makes its noise; ``device`` names
    the phone model (a walker with ``step_len_m`` steps). ``attitude``: the phone lies flat with
    its y axis along the walk, its rotation vector (``Orientation.quat_xyz``) turns with the yaw
    and the gyro's z is the walk's turn rate (+ 0.01 rad/s noise), as a hand-held phone's."""
    rng = np.random.default_rng(seed)
    floor, corners = ROUTES[route]
    corners = rot(corners)
    # steps along the polyline at constant length, with a 2 s stand at the start
    pts, heads = [corners[0]], []
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        d = b - a
        n = int(round(np.hypot(*d) / step_len_m))
        for j in range(1, n + 1):
            pts.append(a + d * j / n)
            heads.append(np.arctan2(d[1], d[0]))
    pts_a = np.array(pts)
    t_steps = 2.0 + np.arange(1, len(pts_a)) / STEP_HZ + rng.normal(0, 0.01, len(pts_a) - 1)
    t_end = t_steps[-1] + 2.0
    t = np.arange(0.0, t_end, 1.0 / FS)
    # acceleration: gravity on z, a bounce peaking at each step
    bump = np.zeros_like(t)
    for ts in t_steps:
        bump += 2.5 * np.exp(-0.5 * ((t - ts) / 0.08) ** 2)
    acc = np.column_stack([rng.normal(0, 0.05, len(t)), rng.normal(0, 0.05, len(t)),
                           9.81 + bump - bump.mean() + rng.normal(0, 0.05, len(t))])
    gyr = rng.normal(0, 0.05, (len(t), 3))
    imu = ImuLog(t, acc, gyr, "phone")
    # yaw: walking direction - C_TRUE, turning at the corners; noise per sample
    seg_t = np.concatenate([[0.0], t_steps])
    psi_steps = np.concatenate([[heads[0]], heads])
    k = np.clip(np.searchsorted(seg_t, t, side="right") - 1, 0, len(psi_steps) - 1)
    yaw = np.unwrap(psi_steps[k]) - C_TRUE + np.radians(yaw_noise_deg) * rng.normal(0, 1, len(t))
    if attitude:  # flat: device-to-world = Rz(yaw), the gyro's z its noise-free rate
        yaw_clean = np.unwrap(psi_steps[k]) - C_TRUE
        half = 0.5 * np.angle(np.exp(1j * yaw))
        quat = np.column_stack([np.zeros(len(t)), np.zeros(len(t)), np.sin(half)])
        quat[np.cos(half) < 0] *= -1.0  # the rotation vector's scalar part is >= 0
        gyr = np.column_stack([rng.normal(0, 0.01, (len(t), 2)),
                               np.gradient(yaw_clean, t) + rng.normal(0, 0.01, len(t))])
        imu = ImuLog(t, acc, gyr, "phone")
        ori = Orientation(t, np.angle(np.exp(1j * yaw)), quat)
    else:
        ori = Orientation(t, np.angle(np.exp(1j * yaw)))
    p = 1000.0 + LEVEL_HPA[floor] + 0.02 * rng.normal() + rng.normal(0, 0.005, len(t[::5]))
    pres = Pressure(t[::5], p)
    # landmarks: presses at the corners (the step that reaches each corner)
    corner_idx = [0]
    acc_n = 0
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        acc_n += int(round(np.hypot(*(b - a)) / step_len_m))
        corner_idx.append(acc_n)
    t_lm = np.array([1.0] + [t_steps[i - 1] + 0.3 for i in corner_idx[1:]])
    lm = Landmarks(t_lm, corners[:, 0], corners[:, 1])
    # WiFi scans every 2 s: log-distance path loss, heard above -95 dBm; 15 dB per floor crossed
    scan_t = np.arange(0.5, t_end, 2.0)
    xy_at = np.column_stack([np.interp(scan_t, seg_t, pts_a[:, 0]),
                             np.interp(scan_t, seg_t, pts_a[:, 1])])
    rows_t, rows_s, rows_id, rows_r = [], [], [], []
    for si, (ts, q) in enumerate(zip(scan_t, xy_at, strict=True)):
        for tid, (tx, ty, tf) in TX.items():
            d = max(float(np.hypot(*(rot(np.array([tx, ty])) - q))), 1.0)
            r = -40.0 - 25.0 * np.log10(d) - 15.0 * abs(tf - floor) + rss_noise_db * rng.normal()
            if r > -95.0:
                rows_t.append(ts)
                rows_s.append(si)
                rows_id.append(tid)
                rows_r.append(round(r))
    wifi = WifiScans(np.array(rows_t), np.array(rows_s), np.array(rows_id), np.array(rows_r,
                                                                                      float))
    meta = new_meta(name=f"{route}_{seed}")
    if device is not None:
        meta["devices"] = {"phone": {"model": device}}
    meta["landmarks_floor"] = [floor] * len(lm)
    s = Session(meta=meta)
    s.imu, s.orientation, s.pressure, s.landmarks = imu, ori, pres, lm
    s.wifi["wifi"] = wifi
    return s


def stair_walk(seed: int) -> Session:
    """A walk that starts on floor 0 and ends on floor -1 (the pressure steps half way)."""
    s = walk("loop", seed)
    lm = s.landmarks
    assert lm is not None and s.pressure is not None
    half = 0.5 * (lm.t_s[0] + lm.t_s[-1])
    p = s.pressure.p_hpa + np.where(s.pressure.t_s > half, LEVEL_HPA[-1], 0.0)
    s.pressure = Pressure(s.pressure.t_s, p)
    s.meta["landmarks_floor"] = [0 if t < half else -1 for t in lm.t_s]
    s.meta["name"] = f"stairs_{seed}"
    return s
