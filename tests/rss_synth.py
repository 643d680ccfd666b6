"""Small synthetic phone + watch WiFi sessions with exact truth, for the RSS block's tests.

Independent of the simulator (``pocketnav.sim``): a rectangular floor, anchors with their own
transmit powers, a walker on a random polyline at constant speed, and RSS =
log-distance loss + spatially correlated shadowing common to both devices (random Fourier
field) + device offset + independent per-scan fading, quantised to integer dBm, with receiver
sensitivity and per-anchor miss probability. The devices scan unsynchronised at ~1 Hz.
"""

from __future__ import annotations

import numpy as np

from pocketnav.records import Anchors, Landmarks, Trajectory, WifiScans
from pocketnav.session import Session, new_meta

ANCHOR_XY = np.array([[0.0, 0.0], [20.0, 2.0], [40.0, 0.0], [5.0, 28.0], [24.0, 30.0],
                      [40.0, 25.0], [12.0, 14.0], [32.0, 12.0]])


def make_session(
    seed: int,
    duration_s: float = 600.0,
    name: str = "synth",
    fading_db: float = 5.0,
    shadow_db: float = 4.0,
    alpha: float = 2.2,
    miss_p: float = 0.25,
    watch: bool = True,
    field_seed: int = 99,
) -> Session:
    """One synthetic walk; ``field_seed`` fixes the building (anchor powers, shadowing field)."""
    rng = np.random.default_rng(seed)
    frng = np.random.default_rng(field_seed)
    k = len(ANCHOR_XY)
    p0 = -38.0 + frng.normal(0, 2.0, k)
    n_f = 30
    kvec = frng.normal(0, 1.0 / 4.0, (k, n_f, 2))  # ~4 m decorrelation
    phase = frng.uniform(0, 2 * np.pi, (k, n_f))

    def shadow(xy: np.ndarray) -> np.ndarray:  # (n, 2) -> (n, k)
        arg = np.einsum("nd,kfd->nkf", xy, kvec) + phase[None]
        return shadow_db * np.sqrt(2.0 / n_f) * np.cos(arg).sum(axis=2)

    # walker: random waypoints in [2, 38] x [2, 28] at 1.2 m/s, truth at 10 Hz
    speed = 1.2
    pts = [np.array([20.0, 15.0])]
    length = 0.0
    while length < speed * duration_s + 10:
        nxt = rng.uniform([2, 2], [38, 28])
        length += float(np.hypot(*(nxt - pts[-1])))
        pts.append(nxt)
    pts = np.array(pts)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    s_cum = np.concatenate([[0], np.cumsum(seg)])
    t_truth = np.arange(0.0, duration_s, 0.1)
    s_t = speed * t_truth
    xy = np.column_stack([np.interp(s_t, s_cum, pts[:, 0]), np.interp(s_t, s_cum, pts[:, 1])])
    idx = np.clip(np.searchsorted(s_cum, s_t, side="right") - 1, 0, len(seg) - 1)
    heading = np.arctan2(*(np.diff(pts, axis=0)[idx][:, ::-1].T))
    truth = Trajectory(t_truth, xy[:, 0], xy[:, 1], "truth", heading_rad=heading)

    def scans(device: str, period_s: float, offset_db: float, t_first: float) -> WifiScans:
        t_scan = t_first + np.cumsum(rng.uniform(0.85, 1.15, int(duration_s / period_s) + 5) * period_s)
        t_scan = t_scan[t_scan < duration_s - 0.1]
        p = np.column_stack([np.interp(t_scan, t_truth, xy[:, 0]), np.interp(t_scan, t_truth, xy[:, 1])])
        d = np.hypot(p[:, None, 0] - ANCHOR_XY[None, :, 0], p[:, None, 1] - ANCHOR_XY[None, :, 1])
        rss = (p0[None] - 10 * alpha * np.log10(np.maximum(d, 0.5)) + shadow(p) + offset_db
               + rng.normal(0, fading_db, d.shape))
        rss = np.round(rss)
        heard = (rss >= -92) & (rng.random(d.shape) > miss_p)
        si, ai = np.nonzero(heard)
        return WifiScans(t_scan[si], si, np.array([f"ap{j}" for j in ai]), np.minimum(rss[si, ai], -1.0),
                         device)

    wifi = {"phone": scans("phone", 1.0, 0.0, 0.2)}
    if watch:
        wifi["watch"] = scans("watch", 1.05, -4.0, 0.65)
    anchors = Anchors(np.array([f"ap{j}" for j in range(k)]), ANCHOR_XY[:, 0], ANCHOR_XY[:, 1])
    lm_i = np.arange(0, len(t_truth), 150)
    landmarks = Landmarks(t_truth[lm_i], xy[lm_i, 0], xy[lm_i, 1])
    meta = new_meta(name=name)
    meta["start_pose"] = {"x_m": float(xy[0, 0]), "y_m": float(xy[0, 1]), "heading_rad": float(heading[0])}
    return Session(meta=meta, wifi=wifi, anchors=anchors, landmarks=landmarks, truth=truth)
