"""Gait rhythm of the thigh pitch: stride period, step-harmonic strength, swing amplitude.

These three numbers let the step detector (:func:`pocketnav.imu.pdr.run_imu`) adapt to where the
phone sits instead of using front-pocket thresholds everywhere (issue 18):

1. **Stride period** ``T`` (one cycle of the instrumented leg = two steps): the lag of the highest
   autocorrelation of the walking pitch within ``[2 / cadence_max, 2 / cadence_min]`` (cadence
   in steps/s of both feet, 1.2-2.4 by default: 0.83-1.67 s). The pitch is resampled on a 50 Hz
   grid, its slow drift (below 0.3 Hz) removed and the still samples set to zero, so pauses do
   not count::

       rho(tau) = sum x(t) x(t + tau) / sum x(t)^2,     T = argmax_{tau in [tau_lo, tau_hi]} rho(tau)

2. **Step-harmonic strength** ``rho(T / 2)``: a thigh swing dominated by its fundamental (one
   cycle per stride, the front pocket) is anti-correlated with itself half a stride later
   (``rho(T/2)`` ~ -0.5 on the front-pocket walks of ``oxford_steps``); a pitch dominated by its
   second harmonic, one bump per step of EITHER foot, is positively correlated (+0.03 / +0.32 on
   the two ``oxford_steps`` back-pocket walks: a phone riding on the buttock tilts with the pelvis
   at every step). Above ``ImuConfig.step_harmonic_min_corr`` the detector low-passes the pitch
   at ``stride_lowpass_ratio / T`` (between the fundamental and the second harmonic), so that
   one cycle per stride remains.

3. **Swing amplitude** ``A``: the median over the walking samples of the peak-to-peak pitch
   within a sliding window of one stride. The minimum cycle amplitude becomes
   ``min(min_pitch_amplitude_deg, max(min_pitch_amplitude_floor_deg, swing_rel_amplitude * A))``:
   unchanged for a front pocket's 25-45 deg swing, lower for a back pocket's 10-15 deg one; and
   never above ``MAX_REL_AMPLITUDE * A`` (the floor must not exceed the swing itself).

4. **Gap fill** (stride band only): with a weak fundamental a single cycle can fall below the
   minimum amplitude, and the detector then reports one cycle for two strides. On
   ``oxford_steps`` Pixel back pocket (stride-band swing 7.2 deg at cut-off 1.5, 10 % of its cycles
   below 5.9 deg) a 6 deg minimum left 18 gaps of ~2 strides and lost 8.9 % of the steps. A gap
   of 1.5-2.5 stride periods between two accepted maxima with no still sample in it (the walker
   did not stop) is filled by the highest maximum at least half a stride from both ends that makes
   a cycle of ``stride_gap_fill_rel`` times the minimum amplitude (:func:`fill_stride_gaps`).

Cadence limits, the correlation threshold, the relative amplitude and its floor are
:class:`~pocketnav.imu.config.ImuConfig` fields, chosen by leave-subject-out / leave-walk-out
cross-validation (:mod:`pocketnav.imu.cv`, docs/imu.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

from pocketnav.imu.config import ImuConfig

FloatArray = NDArray[np.float64]

GRID_HZ = 50.0
"""Rate of the uniform grid the autocorrelation runs on, Hz (the gait is below 5 Hz)."""
DRIFT_HZ = 0.3
"""Pitch content below this is drift, not gait, Hz (removed before the autocorrelation)."""
MAX_REL_AMPLITUDE = 0.9
"""The floor never lifts the minimum cycle amplitude above this fraction of the log's own swing
``A``: a threshold at ``A`` drops about half the cycles of a regular gait. It binds only when
``A`` < floor / 0.9 (6.7 deg for the 6 deg floor): no ``sp_sw_har`` execution (``A`` >= 12.6 deg)
nor ``oxford_steps`` walk at the default (Pixel back pocket: 7.2 deg at cut-off 1.5), but the
accelerometer-only synthetic walker of ``tests/imu/test_steps.py`` (5.9 deg, which kept 9 of its
36 cycles under the 6 deg floor). Chosen after seeing both: that walker needs <= 0.95, and the
Pixel leave-walk-out count is +0.4 % for 0.8-1.0 but +3.5 % at 0.7 (docs/imu.md); with the
seated cue's 0.5 s minimum (the back walks' sign from the step phase) +1.95 % for 0.7-1.0."""


@dataclass(frozen=True)
class GaitRhythm:
    """Stride period, step-harmonic strength and swing amplitude of one log.

    Attributes
    ----------
    stride_period_s : float
        ``T``, s (NaN when the log has too little walking).
    stride_corr : float
        ``rho(T)``, the autocorrelation at the stride period (regularity of the gait).
    half_stride_corr : float
        ``rho(T / 2)``: > ``step_harmonic_min_corr`` means one pitch bump per step.
    swing_amplitude_rad : float
        ``A``, median peak-to-peak pitch over one stride while walking, rad (of the pitch the
        detector uses, i.e. after the stride-band low-pass when that is on).
    stride_band : bool
        Whether the stride-band low-pass was applied.
    min_amplitude_rad : float
        The minimum cycle amplitude the detector used, rad.
    """

    stride_period_s: float
    stride_corr: float
    half_stride_corr: float
    swing_amplitude_rad: float
    stride_band: bool
    min_amplitude_rad: float

    def to_dict(self) -> dict[str, object]:
        def f(v: float) -> float | None:
            return float(v) if np.isfinite(v) else None

        return {"stride_period_s": f(self.stride_period_s), "stride_corr": f(self.stride_corr),
                "half_stride_corr": f(self.half_stride_corr),
                "swing_amplitude_deg": f(np.degrees(self.swing_amplitude_rad)),
                "stride_band": self.stride_band,
                "min_amplitude_deg": f(np.degrees(self.min_amplitude_rad))}


def stride_autocorrelation(
    t_s: FloatArray, pitch_rad: FloatArray, walking: NDArray[np.bool_], config: ImuConfig = ImuConfig()
) -> tuple[float, float, float]:
    """``(T, rho(T), rho(T/2))`` of the walking pitch (see the module docstring).

    Parameters
    ----------
    t_s : (N,) float
        Sample times, s.
    pitch_rad : (N,) float
        Thigh pitch, rad.
    walking : (N,) bool
        Samples that count (the not-still ones).
    config : ImuConfig
        ``cadence_min_steps_per_s`` / ``cadence_max_steps_per_s`` bound the lag.

    Returns
    -------
    (float, float, float)
        NaNs when fewer than two strides of walking are available.
    """
    from pocketnav.imu.placement import lowpass

    t = np.asarray(t_s, dtype=float)
    tau_lo = 2.0 / config.cadence_max_steps_per_s
    tau_hi = 2.0 / config.cadence_min_steps_per_s
    nan = (float("nan"),) * 3
    if t.size < 16 or t[-1] - t[0] < 2 * tau_hi:
        return nan
    tg = np.arange(t[0], t[-1], 1.0 / GRID_HZ)
    y = np.interp(tg, t, np.asarray(pitch_rad, dtype=float))
    on = np.interp(tg, t, np.asarray(walking, dtype=float)) > 0.5
    if on.sum() < 2 * tau_hi * GRID_HZ:
        return nan
    y = y - lowpass(tg, y, DRIFT_HZ)
    y = np.where(on, y - y[on].mean(), 0.0)
    n = y.size
    spec = np.fft.rfft(y, 2 * n)
    ac = np.fft.irfft(np.abs(spec) ** 2, 2 * n)[:n]
    if not ac[0] > 0:
        return nan
    ac = ac / ac[0]
    lags = np.arange(n) / GRID_HZ
    band = (lags >= tau_lo) & (lags <= tau_hi)
    if not band.any():
        return nan
    k = int(np.argmax(np.where(band, ac, -np.inf)))
    period = float(lags[k])
    return period, float(ac[k]), float(np.interp(0.5 * period, lags, ac))


def swing_amplitude(t_s: FloatArray, pitch_rad: FloatArray, walking: NDArray[np.bool_],
                    period_s: float) -> float:
    """Median over the walking samples of the peak-to-peak pitch within one stride, rad.

    The stride's maximum and minimum are ``scipy.ndimage.maximum_filter1d`` / ``minimum_filter1d``
    of ``n`` samples (their default ``reflect`` edges: numpy's ``symmetric`` padding), taken with
    numpy's sliding windows so that the pocket block does not import ``scipy.ndimage`` (~0.05 s
    a command; the same values, ``tests/imu/test_gait_pocket.py``). The windows cost ``n`` per
    sample where scipy's filters cost a constant: 0.06 s against 0.03 s on an hour at 100 Hz with
    a 1.1 s stride, once per log."""
    if not np.isfinite(period_s) or not walking.any() or t_s.size < 2:
        return float("nan")
    n = max(int(round(period_s / float(np.median(np.diff(t_s))))), 2)
    win = sliding_window_view(np.pad(np.asarray(pitch_rad, dtype=float), (n // 2, n - 1 - n // 2),
                                     mode="symmetric"), n)
    pp = win.max(axis=1) - win.min(axis=1)
    return float(np.median(pp[walking]))


def adapt_pitch(
    t_s: FloatArray, pitch_rad: FloatArray, pitch_lp_rad: FloatArray, still: NDArray[np.bool_],
    config: ImuConfig = ImuConfig(),
) -> tuple[FloatArray, GaitRhythm]:
    """The pitch the cycle detector should use and the rhythm that chose it.

    Parameters
    ----------
    t_s : (N,) float
    pitch_rad : (N,) float
        Thigh pitch (unfiltered), rad.
    pitch_lp_rad : (N,) float
        The same low-passed at ``pitch_lowpass_hz`` (returned unchanged unless the stride band
        is needed: then the front-pocket path is exactly the old one).
    still : (N,) bool
    config : ImuConfig

    Returns
    -------
    pitch_for_detection : (N,) float
    rhythm : GaitRhythm
    """
    from pocketnav.imu.placement import lowpass

    walking = ~np.asarray(still, dtype=bool)
    period, c_full, c_half = stride_autocorrelation(t_s, pitch_rad, walking, config)
    p = pitch_lp_rad
    band = bool(np.isfinite(c_half) and c_half > config.step_harmonic_min_corr)
    if band:
        p = lowpass(t_s, pitch_rad, config.stride_lowpass_ratio / period)
    amp = swing_amplitude(t_s, p, walking, period)
    min_amp = np.radians(config.min_pitch_amplitude_deg)
    if np.isfinite(amp) and config.swing_rel_amplitude > 0:
        floor = np.radians(config.min_pitch_amplitude_floor_deg)
        min_amp = min(min_amp, max(floor, config.swing_rel_amplitude * amp), MAX_REL_AMPLITUDE * amp)
    return p, GaitRhythm(period, c_full, c_half, amp, band, float(min_amp))


def detect_steps(t_s: FloatArray, pitch_rad: FloatArray, still: NDArray[np.bool_],
                 config: ImuConfig = ImuConfig(), pitch_lp_rad: FloatArray | None = None) -> tuple[Any, GaitRhythm]:
    """The instrumented leg's cycles from the thigh pitch with the thresholds adapted to the log.

    What :func:`pocketnav.imu.pdr.run_imu` runs after the attitude filter (and what the
    cross-validation re-runs for each candidate configuration without repeating the filter).

    Returns
    -------
    cycles : Cycles
    rhythm : GaitRhythm
    """
    from pocketnav.imu.placement import lowpass
    from pocketnav.imu.steps import detect_cycles, gait_bouts

    lp = lowpass(t_s, pitch_rad, config.pitch_lowpass_hz) if pitch_lp_rad is None else pitch_lp_rad
    p, rhythm = adapt_pitch(t_s, pitch_rad, lp, still, config)
    cycles = detect_cycles(t_s, p, still, config, rhythm.min_amplitude_rad)
    if rhythm.stride_band and config.stride_gap_fill_rel > 0:
        cycles = fill_stride_gaps(t_s, p, still, cycles, rhythm.stride_period_s,
                                  config.stride_gap_fill_rel * rhythm.min_amplitude_rad, config)
    return gait_bouts(cycles, config), rhythm


def fill_stride_gaps(t_s: FloatArray, pitch_rad: FloatArray, still: NDArray[np.bool_], cycles: Any,
                     period_s: float, fill_amplitude_rad: float, config: ImuConfig = ImuConfig()) -> Any:
    """``cycles`` with every gap of 1.5-2.5 strides filled by the best weaker cycle in it.

    Parameters
    ----------
    t_s, pitch_rad, still : (N,)
        The pitch the cycles were detected on.
    cycles : Cycles
        The cycles accepted at the minimum amplitude.
    period_s : float
        The stride period ``T``.
    fill_amplitude_rad : float
        Minimum amplitude of a filling cycle (a detection at this lower threshold supplies the
        candidates).
    config : ImuConfig

    Returns
    -------
    Cycles
        The same object when no gap is filled; otherwise the merged cycles, each minimum the
        lowest pitch since the previous maximum (the first cycle's minimum unchanged).
    """
    from pocketnav.imu.steps import Cycles, detect_cycles

    if len(cycles) < 2 or not np.isfinite(period_s):
        return cycles
    weak = detect_cycles(t_s, pitch_rad, still, config, fill_amplitude_rad)
    t_w = weak.t_max_s
    st = np.asarray(still, dtype=bool)
    add: list[int] = []
    for ia, ib in zip(cycles.i_max[:-1].tolist(), cycles.i_max[1:].tolist(), strict=True):
        a, b = float(t_s[ia]), float(t_s[ib])
        if not 1.5 * period_s <= b - a <= 2.5 * period_s or st[ia:ib + 1].any():
            continue
        j = np.flatnonzero((t_w > a + 0.5 * period_s) & (t_w < b - 0.5 * period_s))
        if j.size:
            add.append(int(weak.i_max[j[np.argmax(pitch_rad[weak.i_max[j]])]]))
    if not add:
        return cycles
    i_max = np.sort(np.concatenate([cycles.i_max, np.asarray(add, dtype=np.int64)]))
    i_min = np.empty_like(i_max)
    i_min[0] = cycles.i_min[0]
    for k in range(1, i_max.size):
        lo, hi = int(i_max[k - 1]), int(i_max[k])
        i_min[k] = lo + int(np.argmin(pitch_rad[lo:hi + 1]))
    # a primary cycle whose previous maximum is unchanged keeps its own minimum
    old = dict(zip(cycles.i_max.tolist(), cycles.i_min.tolist(), strict=True))
    prev_old = {int(b): int(a) for a, b in zip(cycles.i_max[:-1], cycles.i_max[1:], strict=True)}
    for k in range(1, i_max.size):
        m = int(i_max[k])
        if m in old and prev_old.get(m) == int(i_max[k - 1]):
            i_min[k] = old[m]
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(pitch_rad, dtype=float)
    return Cycles(i_max, i_min, t[i_max], t[i_min], p[i_max] - p[i_min], st[i_min])
