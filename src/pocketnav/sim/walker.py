"""The walker: body trajectory, steps and the instrumented thigh's motion on a uniform time grid.

Model (all on a uniform grid of ``GRID_DT_S``; sensors later sample it at their own instants):

- Speed along the path ``v(s) = v0 (1 + sigma_rel g(s)) w_turn(s) w_ramp(s)`` with ``g`` a unit
  Gauss-Markov process in distance (correlation ``speed_corr_m``), ``w_turn`` a Gaussian dip
  (depth growing with the turn angle, ``turn_speed_factor`` at 90 deg) around each turn and
  ``w_ramp`` the acceleration from / deceleration to a pause. Pauses at some landmark turns
  (``stop_prob`` or the walk's own ``stops``), standing still at the start and the end.
  Time of arc length: ``t(s) = int ds / v(s)`` + pauses; inverted to ``s(t)``; the positions and the
  heading are smoothed with a Gaussian of ``SMOOTH_S`` (finite jerk, smooth turn entry).
- Steps: cadence ``f = v / L(v)`` with ``L(v) = L0 + k (v - v0)``; the step phase ``phi = int f dt``
  is scaled to an integer number of steps per walking bout; step events where ``phi`` crosses an
  integer, each time perturbed by ``step_time_jitter_rel``; a step's length is the distance walked
  between consecutive events (so the lengths sum exactly to the walked distance).
- Thigh pitch (instrumented right leg; its heel strikes are the odd events of a bout): one cycle per
  stride, rising (swing, ``swing_fraction`` of the stride) from ``theta_min`` to ``theta_max`` at
  the heel strike, then falling (stance). Amplitude from the walker's own step model
  ``delta_theta = (S - b) / a + e``, ``e ~ N(0, (sigma_S / a)^2)``, with ``S`` the stride's mean step
  length, ``theta_max = f_max delta_theta``, ``theta_min = -(1 - f_max) delta_theta``: the
  peak-to-peak of each cycle is ``delta_theta`` (up to the 20 ms smoothing of the reversals).
  Interpolation between the extremes: a blend of half-cosine and linear (``pitch_linear_share``). Heel-strike transients (damped oscillation) on the pitch.
  Thigh yaw / roll: multiples of the pitch plus the pelvis rotation / obliquity at the stride
  frequency. A band-limited (``wobble_band_hz``) random wobble of all three angles stands for the
  soft tissue and the loose pocket (its rate std ``wobble_rate_dps``): it turns the phone about
  itself, not the femur about the hip (:mod:`pocketnav.sim.imu` keeps it out of the lever arm);
  all gait terms fade out when standing.
- Body: hip bounce ``-A_b (1 + cos 2 pi phi) / 2`` (lowest at heel strike), lateral sway
  ``A_l sin(pi phi)`` (stride period), forward surge ``A_s sin(2 pi phi)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d
from scipy.signal import butter, lfilter, sosfiltfilt

from pocketnav.sim.geometry import PathGeometry, build_path
from pocketnav.sim.scenario_types import Walk, Walker

FloatArray = NDArray[np.float64]

GRID_DT_S = 0.005
"""Time step of the internal motion grid, s (200 Hz)."""
SMOOTH_S = 0.12
"""Gaussian smoothing of the body position and heading, s."""
DS_M = 0.05
"""Arc-length step of the speed profile, m."""
REVERSAL_S = 0.015
"""Gaussian smoothing of the thigh pitch (finite angular acceleration at the reversals), s."""
RAMP_M = 1.5
"""Distance over which the walker slows to a pause (and speeds up after it), m."""
IMPACT_OTHER_LEG = 0.4
"""Share of the other leg's heel-strike transient felt by the instrumented thigh."""


@dataclass(frozen=True)
class Motion:
    """The walker's exact motion on the uniform grid ``t_s``.

    Attributes
    ----------
    t_s : (G,) float
        Grid times, s (uniform, ``GRID_DT_S``), starting at 0.
    x_m, y_m : (G,) float
        Body centre position in ``n``, m.
    heading_rad : (G,) float
        Body heading (unwrapped, continuous), rad.
    v_mps : (G,) float
        Horizontal speed of the body centre, m/s.
    phase : (G,) float
        Step phase (integer at step events, constant while standing).
    pitch_rad, thigh_yaw_rad, thigh_roll_rad : (G,) float
        Instrumented-thigh angles (see :mod:`pocketnav.sim.walker`).
    hip_up_m, sway_m, surge_m : (G,) float
        Hip oscillations: vertical, lateral (right positive), forward, m.
    wobble_rad : (3, G) float
        The soft-tissue / loose-pocket wobble (pitch, yaw, roll) inside those angles: it turns the
        phone about itself in the pocket, so it moves the phone's attitude and not its position.
    step_t_s, step_len_m, step_dpitch_rad : (S,) float
        True step events of both legs, their lengths and the instrumented leg's cycle amplitude.
    step_instrumented : (S,) bool
        Whether the event is a heel strike of the instrumented leg (a thigh-pitch maximum).
    landmark_t_s : (L,) float
        When the walker is at each landmark (before the human press error), s; a pause pressed on
        arrival and on leaving gives two.
    landmark_xy_m : (L, 2) float
        The landmarks: the landmark waypoints and the points added between them, m.
    stops_t_s : (Q, 2) float
        Start and end of each pause, s.
    geometry : PathGeometry
    """

    t_s: FloatArray
    x_m: FloatArray
    y_m: FloatArray
    heading_rad: FloatArray
    v_mps: FloatArray
    phase: FloatArray
    pitch_rad: FloatArray
    thigh_yaw_rad: FloatArray
    thigh_roll_rad: FloatArray
    hip_up_m: FloatArray
    sway_m: FloatArray
    surge_m: FloatArray
    wobble_rad: FloatArray
    step_t_s: FloatArray
    step_len_m: FloatArray
    step_dpitch_rad: FloatArray
    step_instrumented: NDArray[np.bool_]
    landmark_t_s: FloatArray
    landmark_xy_m: FloatArray
    stops_t_s: FloatArray
    geometry: PathGeometry

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def walked_m(self) -> float:
        return float(np.sum(np.hypot(np.diff(self.x_m), np.diff(self.y_m))))


def gauss_markov(rng: np.random.Generator, n: int, step: float, corr: float) -> FloatArray:
    """Unit-variance first-order Gauss-Markov sequence, stationary from the first sample.

    ``g_k = c g_{k-1} + sqrt(1 - c^2) w_k``, ``c = exp(-step / corr)``.
    """
    c = float(np.exp(-step / corr))
    w = rng.standard_normal(n)
    if n == 0:
        return w
    g0 = w[0]
    y, _ = lfilter([np.sqrt(1.0 - c * c)], [1.0, -c], w[1:], zi=[c * g0])
    return np.concatenate([[g0], y])


def _cosine_knots(t: FloatArray, kt: FloatArray, kv: FloatArray, linear_share: float = 0.0
                  ) -> FloatArray:
    """Interpolation through knots: a blend of half-cosine (zero slope at the knots) and linear.

    ``w(u) = (1 - beta) (1 - cos(pi u)) / 2 + beta u``; ``beta > 0`` gives the sharp reversals at
    the extremes seen in real thigh rates (smoothed afterwards to a finite angular acceleration).
    """
    i = np.clip(np.searchsorted(kt, t, side="right") - 1, 0, len(kt) - 2)
    t0, t1 = kt[i], kt[i + 1]
    u = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    w = (1.0 - linear_share) * 0.5 * (1.0 - np.cos(np.pi * u)) + linear_share * u
    return kv[i] + (kv[i + 1] - kv[i]) * w


def _impacts(t: FloatArray, ev: FloatArray, leg: NDArray[np.bool_], walker: Walker) -> FloatArray:
    """Heel-strike transients on the thigh pitch: a damped oscillation after each heel strike.

    ``A exp(-u / tau) sin(2 pi f u)`` for ``u = t - t_hs >= 0``; the other leg's strikes reach the
    instrumented thigh attenuated (``IMPACT_OTHER_LEG``).
    """
    out = np.zeros_like(t)
    if walker.impact_rate_dps <= 0 or len(ev) == 0:
        return out
    w = 2.0 * np.pi * walker.impact_freq_hz
    amp = np.radians(walker.impact_rate_dps) / w
    n_win = int(np.ceil(5.0 * walker.impact_tau_s / GRID_DT_S))
    k = np.arange(n_win)
    u = k * GRID_DT_S
    kern = np.exp(-u / walker.impact_tau_s) * np.sin(w * u)
    i0 = np.searchsorted(t, ev)
    gain = np.where(leg, 1.0, IMPACT_OTHER_LEG) * amp
    for i, a in zip(i0, gain, strict=True):
        j = min(len(t), i + n_win)
        out[i:j] += a * kern[: j - i]
    return out


def _wobble(rng: np.random.Generator, n: int, walker: Walker, walking: FloatArray) -> FloatArray:
    """(3, n) band-limited wobble angles (pitch, yaw, roll) whose rate has std ``wobble_rate_dps``."""
    if walker.wobble_rate_dps <= 0:
        return np.zeros((3, n))
    lo, hi = walker.wobble_band_hz
    sos = butter(2, [lo, hi], btype="band", fs=1.0 / GRID_DT_S, output="sos")
    a = sosfiltfilt(sos, rng.standard_normal((3, n)), axis=1)
    rate = np.gradient(a, GRID_DT_S, axis=1)
    a *= np.radians(walker.wobble_rate_dps) / np.std(rate, axis=1, keepdims=True)
    return a * walking[None, :]


def simulate_motion(walker: Walker, walk: Walk, rng: np.random.Generator) -> Motion:
    """Simulate the walker along ``walk`` (see the module docstring for the model)."""
    geom = build_path(walk.xy_m, walker.turn_radius_m)
    length = geom.length_m
    v0 = walk.speed_mps if walk.speed_mps is not None else walker.speed_mps
    wps = geom.waypoint_s_m
    n_wp = len(wps)

    # --- pauses: at the walk's own stop waypoints, or randomly at interior landmark waypoints
    u_stop = rng.random(n_wp)
    d_stop = walker.stop_min_s + (walker.stop_max_s - walker.stop_min_s) * rng.random(n_wp)
    if walk.stops is not None:
        stop_idx = [i for i in walk.stops if 0 < i < n_wp - 1]
    else:
        stop_idx = [i for i in walk.landmarks if 0 < i < n_wp - 1 and u_stop[i] < walker.stop_prob]
    stop_idx = [i for i in stop_idx if d_stop[i] > 0]

    # --- speed profile in distance
    s = np.arange(0.0, length, DS_M)
    s = np.unique(np.concatenate([s, [length], wps[stop_idx]]))
    g = gauss_markov(rng, len(s), DS_M, walker.speed_corr_m)
    v = v0 * np.clip(1.0 + walker.speed_sigma_rel * g, 0.5, 1.5)
    d = np.diff(walk.xy_m, axis=0)
    hd = np.arctan2(d[:, 1], d[:, 0])
    turns = np.abs(np.angle(np.exp(1j * np.diff(hd))))
    for j, a in enumerate(turns, start=1):
        depth = (1.0 - walker.turn_speed_factor) * min(a / (np.pi / 2), 1.5)
        v *= 1.0 - depth * np.exp(-(((s - wps[j]) / 1.5) ** 2))
    rest = np.concatenate([[0.0, length], wps[stop_idx]])
    dist = np.min(np.abs(s[:, None] - rest[None, :]), axis=1)
    v *= np.clip(np.sqrt(dist / RAMP_M), 0.2, 1.0)
    dt_s = np.diff(s) * 2.0 / (v[1:] + v[:-1])
    t_of_s = walker.start_still_s + np.concatenate([[0.0], np.cumsum(dt_s)])
    stops = []
    for i in sorted(stop_idx):
        j = int(np.flatnonzero(s == wps[i])[0])
        stops.append((t_of_s[j], t_of_s[j] + d_stop[i]))
        s = np.insert(s, j + 1, s[j])
        t_of_s = np.insert(t_of_s, j + 1, t_of_s[j])
        t_of_s[j + 1:] += d_stop[i]
    t_walk_end = float(t_of_s[-1])
    t_end = t_walk_end + walker.end_still_s
    n_grid = int(np.floor(t_end / GRID_DT_S)) + 1
    t: FloatArray = np.arange(n_grid, dtype=np.float64) * GRID_DT_S
    s_raw = np.interp(t, t_of_s, s)
    x_raw, y_raw, h_raw = geom.at(s_raw)
    sig = SMOOTH_S / GRID_DT_S
    x = gaussian_filter1d(x_raw, sig, mode="nearest")
    y = gaussian_filter1d(y_raw, sig, mode="nearest")
    h = gaussian_filter1d(h_raw, sig, mode="nearest")
    vx, vy = np.gradient(x, GRID_DT_S), np.gradient(y, GRID_DT_S)
    speed = np.hypot(vx, vy)
    dist_t = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])

    # --- steps: cadence from speed, an integer number of steps per bout
    step_len = np.maximum(0.25, walker.step_length_m + walker.step_length_per_speed_s * (speed - v0))
    freq = speed / step_len
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (freq[1:] + freq[:-1]) * GRID_DT_S)])
    # walking bouts: from the start (or a pause's middle) to the next pause's middle (or the end)
    bout_t1 = [0.5 * (a + b) for a, b in stops] + [t_walk_end + 0.5 * walker.end_still_s]
    bout_t0 = [max(0.0, walker.start_still_s - 0.5 * min(walker.start_still_s, 1.0))] + bout_t1[:-1]
    ev_t: list[float] = []
    ev_leg: list[bool] = []
    bout_of: list[int] = []
    phase = np.zeros(n_grid)
    k_done = 0
    for b in range(len(bout_t0)):
        i0, i1 = np.searchsorted(t, [bout_t0[b], bout_t1[b]])
        i1 = min(i1, n_grid - 1)
        c = cum[i0:i1 + 1] - cum[i0]
        total = float(c[-1])
        n_steps = max(1, int(round(total)))
        c = c * (n_steps / total) if total > 0 else np.linspace(0.0, n_steps, len(c))
        c = c + np.linspace(0.0, 1e-9, len(c))  # strictly increasing for the inversion
        tk = np.interp(np.arange(1, n_steps + 1), c, t[i0:i1 + 1])
        dur = np.diff(np.concatenate([[t[i0]], tk]))
        tk = tk + walker.step_time_jitter_rel * dur * rng.standard_normal(n_steps)
        tk = np.maximum.accumulate(np.clip(tk, t[i0] + 1e-3, t[i1]))
        tk = tk + np.arange(n_steps) * 1e-6
        ev_t += tk.tolist()
        ev_leg += [(k % 2) == 0 for k in range(n_steps)]  # events 1, 3, 5... (index 0, 2...) = right
        bout_of += [b] * n_steps
        phase[i0:i1 + 1] = k_done + np.interp(t[i0:i1 + 1], np.concatenate([[t[i0]], tk]),
                                              np.arange(n_steps + 1.0))
        phase[i1 + 1:] = k_done + n_steps
        k_done += n_steps
    ev = np.array(ev_t)
    leg = np.array(ev_leg, bool)
    bout = np.array(bout_of)
    phase = gaussian_filter1d(phase, 0.05 / GRID_DT_S, mode="nearest")
    d_ev = np.interp(ev, t, dist_t)
    d_prev = np.empty_like(d_ev)
    for b in np.unique(bout):
        m = np.flatnonzero(bout == b)
        start_t = bout_t0[b]
        d_prev[m[0]] = np.interp(start_t, t, dist_t)
        d_prev[m[1:]] = d_ev[m[:-1]]
    lens = d_ev - d_prev

    # --- thigh pitch amplitude per instrumented event, and the knots of its waveform
    a_m, b_m = walker.step_model_a_m_per_rad, walker.step_model_b_m
    dpitch_ev = np.full(len(ev), np.nan)
    e_model = rng.standard_normal(len(ev)) * walker.step_model_sigma_m / a_m
    knots_t: list[float] = [0.0]
    knots_v: list[float] = [0.0]
    for b in np.unique(bout):
        m = np.flatnonzero(bout == b)
        t0b = bout_t0[b] if b == 0 else max(bout_t0[b], knots_t[-1] + 0.01)
        knots_t.append(t0b)
        knots_v.append(0.0)
        prev_max_t = t0b
        for q, k in enumerate(m):
            if not leg[k]:
                continue
            stride_s = lens[k] if q == 0 else 0.5 * (lens[k] + lens[m[q - 1]])
            dp = max(0.05, (stride_s - b_m) / a_m + e_model[k])
            dpitch_ev[k] = dp
            t_prev = ev[m[q - 2]] if q >= 2 else ev[k] - 2.0 * (ev[k] - (ev[m[q - 1]] if q else t0b))
            t_min = ev[k] - walker.swing_fraction * (ev[k] - t_prev)
            if t_min > prev_max_t + 0.02:
                knots_t.append(t_min)
                knots_v.append(-(1.0 - walker.pitch_max_fraction) * dp)
            knots_t.append(ev[k])
            knots_v.append(walker.pitch_max_fraction * dp)
            prev_max_t = ev[k]
        last = ev[m[-1]]
        step_dur = last - (ev[m[-2]] if len(m) > 1 else t0b)
        t_rest = last + max(0.6 * step_dur, 0.35)  # the thigh settles back to vertical
        knots_t.append(max(t_rest, knots_t[-1] + 0.02))
        knots_v.append(0.0)
    knots_t.append(max(t[-1], knots_t[-1] + 0.01))
    knots_v.append(0.0)
    kt, kv = np.array(knots_t), np.array(knots_v)
    keep = np.concatenate([[True], np.diff(kt) > 1e-6])
    pitch = _cosine_knots(t, kt[keep], kv[keep], walker.pitch_linear_share)
    pitch = gaussian_filter1d(pitch, REVERSAL_S / GRID_DT_S, mode="nearest")
    pitch += _impacts(t, ev, leg, walker)
    # the other leg's step carries the amplitude of the instrumented stride it belongs to
    idx = np.flatnonzero(np.isfinite(dpitch_ev))
    if idx.size:
        nxt = np.clip(np.searchsorted(idx, np.arange(len(ev))), 0, idx.size - 1)
        fill = dpitch_ev[idx[nxt]]
        same = bout[idx[nxt]] == bout
        prv = np.clip(np.searchsorted(idx, np.arange(len(ev)), side="right") - 1, 0, idx.size - 1)
        dpitch_ev = np.where(np.isfinite(dpitch_ev), dpitch_ev,
                             np.where(same, fill, dpitch_ev[idx[prv]]))

    walking = np.clip(speed / (0.5 * v0), 0.0, 1.0)
    hip_up = -walker.bounce_m * 0.5 * (1.0 + np.cos(2 * np.pi * phase)) * walking
    sway = walker.sway_m * np.sin(np.pi * phase) * walking
    surge = walker.surge_m * np.sin(2 * np.pi * phase) * walking

    stride = np.pi * phase  # one stride = two steps
    yaw = walker.thigh_yaw_per_pitch * pitch + np.radians(walker.pelvis_yaw_deg) * np.sin(stride) * walking
    roll = walker.thigh_roll_per_pitch * pitch + np.radians(walker.pelvis_roll_deg) * np.cos(
        stride) * walking
    wob = _wobble(rng, len(t), walker, walking)
    pitch, yaw, roll = pitch + wob[0], yaw + wob[1], roll + wob[2]
    # drawn last, so the walker's other draws do not depend on the landmark protocol
    lm_t, lm_xy = _landmarks(walker, walk, geom, s, t_of_s, stops, stop_idx, rng)
    return Motion(t, x, y, h, speed, phase, pitch, yaw, roll, hip_up, sway, surge, wob, ev, lens, dpitch_ev, leg,
                  lm_t, lm_xy, np.array(stops, float).reshape(-1, 2), geom)


def _landmarks(walker: Walker, walk: Walk, geom: PathGeometry, s: FloatArray, t_of_s: FloatArray,
               stops: list[tuple[float, float]], stop_idx: list[int], rng: np.random.Generator
               ) -> tuple[FloatArray, FloatArray]:
    """Landmark times (the walker at the landmark, before the press error) and positions.

    The path's landmark waypoints, plus equally spaced points on the walked path wherever two
    consecutive ones are more than ``landmark_spacing_max_m`` of walk apart; a pause at a landmark
    waypoint adds a second press at the same place when the walker leaves, with probability
    ``stop_two_presses_prob``.
    """
    wps = geom.waypoint_s_m
    lm_idx = np.array(walk.landmarks, int)
    s_lm = list(wps[lm_idx])
    xy = [walk.xy_m[i] for i in lm_idx]
    if walker.landmark_spacing_max_m > 0:
        s_new, xy_new = [s_lm[0]], [xy[0]]
        for k in range(1, len(s_lm)):
            gap = s_lm[k] - s_lm[k - 1]
            n = int(np.ceil(gap / walker.landmark_spacing_max_m - 1e-9))
            for j in range(1, n):
                sj = s_lm[k - 1] + gap * j / n
                px, py, _ = geom.at(np.array([sj]))
                s_new.append(sj)
                xy_new.append(np.array([px[0], py[0]]))
            s_new.append(s_lm[k])
            xy_new.append(xy[k])
        s_lm, xy = s_new, xy_new
    s_arr = np.array(s_lm)
    # the time the walker is at a landmark: arrival (first time s reaches it)
    t_lm = np.interp(s_arr, s + np.arange(len(s)) * 1e-12, t_of_s)
    t_lm[s_arr <= 0.0] = walker.start_still_s
    u = rng.random(len(wps))
    t_out, xy_out = list(t_lm), list(xy)
    for (_, t_leave), i in zip(stops, sorted(stop_idx), strict=True):
        if i in walk.landmarks and u[i] < walker.stop_two_presses_prob:
            t_out.append(t_leave)
            xy_out.append(walk.xy_m[i])
    order = np.argsort(np.array(t_out), kind="stable")
    return np.array(t_out)[order], np.array(xy_out, float).reshape(-1, 2)[order]
