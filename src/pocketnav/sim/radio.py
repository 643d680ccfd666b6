"""WiFi RSS of the phone and the watch.

For device ``k`` at position ``p`` (heading ``psi``) and anchor ``a``::

    P = P0_a - 10 alpha log10(max(d, d_min) / d0)       log-distance loss
        - sum(wall losses crossed by the segment p -> a)
        + S_a(p)                                         correlated shadowing, shared by devices
        + o_k                                            device offset
        - L_k max(0, -cos(beta))                         body shadowing
        + F                                              per-scan fading, F ~ N(0, sigma_k^2)

with ``beta`` the angle between the device's outward direction (``psi + azimuth_k`` plus the arm
swing for a watch) and the direction to the anchor. ``S_a`` is a Gaussian random field per anchor
(std ``shadowing_sigma_db``, Gaussian correlation ``exp(-(r/dc)^2)``), made by Gaussian filtering
white noise on a grid and interpolated bilinearly. The reported value is ``round(P)`` (integer dBm),
kept when ``P >= sensitivity`` and the scan did not miss the anchor (probability
``1 - (1 - miss_a)(1 - miss_k)``). Scans follow a jittered ~1 Hz clock of their own per device
(random phase: the devices are unsynchronised); rows of a scan are time-stamped across the scan by
channel. Source of the model form: the classic log-distance + log-normal shadowing model
(Rappaport, *Wireless Communications*, ch. 4) with Gudmundson-type correlated shadowing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter, map_coordinates

from pocketnav.records import WifiScans
from pocketnav.sim.geometry import wall_loss_db
from pocketnav.sim.scenario_types import Scenario, WifiDevice
from pocketnav.sim.walker import Motion

FloatArray = NDArray[np.float64]
MARGIN_M = 10.0


@dataclass(frozen=True)
class ShadowingFields:
    """One shadowing field per anchor on a common grid.

    Attributes
    ----------
    x0_m, y0_m, step_m : float
        Grid origin and spacing, m.
    fields_db : (K, NY, NX) float
        Field values, dB.
    """

    x0_m: float
    y0_m: float
    step_m: float
    fields_db: FloatArray

    def at(self, k: NDArray[np.int64], x_m: FloatArray, y_m: FloatArray) -> FloatArray:
        """Field of anchor ``k[i]`` at ``(x_m[i], y_m[i])``, dB (bilinear)."""
        gx = (np.asarray(x_m) - self.x0_m) / self.step_m
        gy = (np.asarray(y_m) - self.y0_m) / self.step_m
        out = np.empty(len(gx))
        for kk in np.unique(k):
            m = k == kk
            out[m] = map_coordinates(self.fields_db[kk], [gy[m], gx[m]], order=1, mode="nearest")
        return out


def shadowing_fields(scenario: Scenario, rngs: list[np.random.Generator]) -> ShadowingFields:
    """Draw the anchors' shadowing fields (``rngs``: one generator per anchor)."""
    rm = scenario.radio
    x0, y0, x1, y1 = scenario.floor.bbox_m
    step = rm.shadowing_grid_m
    x0, y0 = x0 - MARGIN_M, y0 - MARGIN_M
    nx = int(np.ceil((x1 + MARGIN_M - x0) / step)) + 1
    ny = int(np.ceil((y1 + MARGIN_M - y0) / step)) + 1
    # Gaussian filter of std s (cells) on unit white noise: covariance exp(-r^2 / (4 s^2)), variance
    # 1 / (4 pi s^2); correlation 1/e at r = dc  ->  s = dc / 2.
    s_cells = rm.shadowing_decorrelation_m / (2.0 * step)
    fields = np.empty((len(rngs), ny, nx))
    for k, rng in enumerate(rngs):
        w = rng.standard_normal((ny, nx))
        f = gaussian_filter(w, s_cells, mode="wrap", truncate=4.0)
        fields[k] = f * (rm.shadowing_sigma_db * np.sqrt(4.0 * np.pi) * s_cells)
    return ShadowingFields(x0, y0, step, fields)


def scan_times(dev: WifiDevice, duration_s: float, rng: np.random.Generator) -> FloatArray:
    """Scan start times over ``[0, duration_s]``: random phase, jittered period."""
    n = int(duration_s / dev.scan_period_s * 1.5) + 5
    dt = np.maximum(dev.scan_period_s + dev.scan_jitter_s * rng.standard_normal(n),
                    max(0.3 * dev.scan_period_s, dev.scan_duration_s + 1e-3))
    t = rng.random() * dev.scan_period_s + np.concatenate([[0.0], np.cumsum(dt[:-1])])
    return t[t <= duration_s - dev.scan_duration_s]


def simulate_wifi(scenario: Scenario, device: str, motion: Motion, fields: ShadowingFields,
                  rng: np.random.Generator) -> WifiScans:
    """One device's scans along the walk (see the module docstring)."""
    dev = scenario.devices[device].wifi
    rm = scenario.radio
    ts = scan_times(dev, motion.duration_s, rng)
    anchors = scenario.anchors
    k_a = len(anchors)
    ch = np.array([a.channel for a in anchors], float)
    offs = dev.scan_duration_s * (ch - 1.0) / 13.0
    t = (ts[:, None] + offs[None, :]).ravel()
    sid = np.repeat(np.arange(len(ts)), k_a)
    k = np.tile(np.arange(k_a), len(ts))
    x = np.interp(t, motion.t_s, motion.x_m)
    y = np.interp(t, motion.t_s, motion.y_m)
    psi = np.interp(t, motion.t_s, motion.heading_rad)
    phase = np.interp(t, motion.t_s, motion.phase)
    axy = scenario.anchor_xy_m
    dx, dy = axy[k, 0] - x, axy[k, 1] - y
    d = np.maximum(np.hypot(dx, dy), rm.min_distance_m)
    p0 = np.array([a.p0_dbm for a in anchors])[k]
    p = p0 - 10.0 * rm.exponent * np.log10(d / rm.ref_distance_m)
    p -= wall_loss_db(np.column_stack([x, y]), axy[k], scenario.floor.segments_m,
                      scenario.floor.segment_loss_db)
    p += fields.at(k, x, y)
    p += dev.offset_db
    outward = psi + np.radians(dev.body_azimuth_deg) + np.radians(dev.arm_swing_deg) * np.sin(np.pi * phase)
    beta = np.arctan2(dy, dx) - outward
    p -= dev.body_loss_db * np.maximum(0.0, -np.cos(beta))
    p += dev.fading_sigma_db * rng.standard_normal(len(p))
    miss = np.array([a.miss_prob for a in anchors])[k]
    heard = rng.random(len(p)) >= 1.0 - (1.0 - miss) * (1.0 - dev.miss_prob)
    rss = np.clip(np.round(p), -130.0, -1.0)
    keep = heard & (p >= dev.sensitivity_dbm)
    t, sid, k, rss = t[keep], sid[keep], k[keep], rss[keep]
    order = np.lexsort((k, t, sid))
    ids = np.array(scenario.anchor_ids)
    return WifiScans(np.round(t[order], 6), sid[order], ids[k[order]], rss[order], device)
