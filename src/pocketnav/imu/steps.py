"""Steps from the thigh pitch (Correa et al. 2016, Sec. 2.1; SPEC "1. IMU processing").

Model
-----
Each maximum of the thigh pitch ``theta`` (maximum hip flexion, just before the instrumented foot
lands) is one step of the instrumented leg. Its amplitude ``delta_theta = theta_max - theta_min``
uses the minimum (maximum hip extension) between the previous maximum and this one; the step
length is ``S = a * delta_theta + b`` (:class:`~pocketnav.imu.config.StepModel`).

Detection (a compiled single pass over the samples,
:func:`pocketnav.imu._kernels.detect_cycles_kernel`):

1. alternating extrema of the low-passed pitch with hysteresis ``h = min_amplitude / 2`` (a
   maximum is confirmed once the pitch has fallen ``h`` below it, a minimum once it has risen
   ``h`` above it);
2. a maximum is a cycle if ``theta_max - theta_min >= min_pitch_amplitude``, the phone is not still
   at that instant (moving std of the gyro / specific-force norm, see
   :func:`pocketnav.imu.placement.motion_masks`), and it comes at least ``min_cycle_s`` after the
   previous cycle (otherwise the higher of the two maxima is kept);
3. a minimum older than ``max_cycle_s`` before its maximum (the walker stood still in between)
   is replaced by the lowest pitch within ``max_cycle_s`` before the maximum; a minimum at the
   first sample of the log is no valley and does not open a cycle;
4. a cycle must belong to a gait bout (:func:`gait_bouts`, issue 18): consecutive maxima
   ``min_cycle_s`` to ``max_cycle_s`` apart chain into a bout; a cycle at a bout's edge whose
   amplitude exceeds ``gait_bout_edge_max_rel`` times the median amplitude of the log's cycles is
   dropped (repeatedly, from both ends), and so is a bout left with fewer than
   ``gait_bout_min_cycles`` cycles: the phone going into or out of a pocket at a walk's ends
   turns the thigh frame through tens of degrees once, which is no stride.

Reporting both feet
-------------------
One pitch cycle of the instrumented leg contains two steps, one of each foot. :func:`cycles_to_steps`
reports BOTH, so step counts are "steps of both feet" (as foot-switch ground truth counts them):
the other foot's step at the cycle's minimum (the instrumented hip is maximally extended when the
other foot lands) and the instrumented foot's step at the maximum, each with the cycle's
``delta_theta`` and length ``S``. The walked distance of a cycle is therefore ``2 S``.
Exception: when the phone was still at the cycle's minimum (the walker set off from standing with
the instrumented leg: the minimum is the standing posture, the other foot has not stepped), the
cycle holds only the instrumented foot's step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pocketnav.imu._kernels import detect_cycles_kernel
from pocketnav.imu.config import ImuConfig, StepModel
from pocketnav.records import Steps

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Cycles:
    """Detected pitch cycles of the instrumented leg.

    Attributes
    ----------
    i_max, i_min : (C,) int
        Sample index of the cycle's pitch maximum and of its preceding minimum.
    t_max_s, t_min_s : (C,) float
        Their times, s.
    delta_pitch_rad : (C,) float
        ``theta_max - theta_min``, rad.
    from_rest : (C,) bool
        The phone was still at the minimum: the cycle holds one step only.
    """

    i_max: NDArray[np.int64]
    i_min: NDArray[np.int64]
    t_max_s: FloatArray
    t_min_s: FloatArray
    delta_pitch_rad: FloatArray
    from_rest: NDArray[np.bool_]

    def __len__(self) -> int:
        return int(self.i_max.size)

    def take(self, keep: NDArray[np.bool_]) -> Cycles:
        """The cycles where ``keep`` (a (C,) mask) is true."""
        return Cycles(self.i_max[keep], self.i_min[keep], self.t_max_s[keep], self.t_min_s[keep],
                      self.delta_pitch_rad[keep], self.from_rest[keep])


def detect_cycles(
    t_s: FloatArray, pitch_rad: FloatArray, still: NDArray[np.bool_], config: ImuConfig = ImuConfig(),
    min_amplitude_rad: float | None = None,
) -> Cycles:
    """Pitch cycles of the instrumented leg from a (low-passed) thigh pitch.

    Parameters
    ----------
    t_s : (N,) float
        Sample times, s (irregular spacing is fine).
    pitch_rad : (N,) float
        Thigh pitch, rad (low-pass it first, e.g. with :func:`pocketnav.imu.placement.lowpass`).
    still : (N,) bool
        Still samples (no step is accepted there).
    config : ImuConfig
    min_amplitude_rad : float, optional
        Minimum cycle amplitude, rad (default ``config.min_pitch_amplitude_deg``; :func:`run_imu`
        passes the one adapted to the log's swing, :func:`pocketnav.imu.gait.adapt_pitch`).

    Returns
    -------
    Cycles
    """
    t = np.ascontiguousarray(t_s, dtype=np.float64)
    p = np.ascontiguousarray(pitch_rad, dtype=np.float64)
    s = np.ascontiguousarray(still, dtype=np.bool_)
    amp = np.radians(config.min_pitch_amplitude_deg) if min_amplitude_rad is None else min_amplitude_rad
    i_max, i_min = detect_cycles_kernel(t, p, s, float(amp),
                                        float(config.min_cycle_s), float(config.max_cycle_s))
    return Cycles(i_max, i_min, t[i_max], t[i_min], p[i_max] - p[i_min], s[i_min])


def gait_bouts(cycles: Cycles, config: ImuConfig = ImuConfig()) -> Cycles:
    """The cycles that belong to a gait bout (detection rule 4 of the module docstring).

    A bout is a maximal chain of cycles whose consecutive maxima are ``min_cycle_s`` to
    ``max_cycle_s`` apart (the detector's own stride bounds; a longer gap already starts a new
    bout for the minimum search). From each end of a bout, cycles with ``delta_pitch >
    gait_bout_edge_max_rel * median(delta_pitch)`` (the median over all the log's cycles) are
    dropped until one is not; a bout left with fewer than ``gait_bout_min_cycles`` cycles is
    dropped whole. A large cycle inside a bout is kept (a bout's walking brackets it).

    Returns
    -------
    Cycles
        The same object when nothing is dropped.
    """
    c = len(cycles)
    n_min = int(config.gait_bout_min_cycles)
    rel = float(config.gait_bout_edge_max_rel)
    if c == 0:
        return cycles
    amp = cycles.delta_pitch_rad
    big = amp > rel * float(np.median(amp))
    dt = np.diff(cycles.t_max_s)
    link = (dt >= config.min_cycle_s) & (dt <= config.max_cycle_s)
    starts = np.concatenate([[0], np.flatnonzero(~link) + 1])
    ends = np.concatenate([starts[1:], [c]])
    keep = np.zeros(c, dtype=bool)
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        while a < b and big[a]:
            a += 1
        while b > a and big[b - 1]:
            b -= 1
        if b - a >= n_min:
            keep[a:b] = True
    if keep.all():
        return cycles
    return cycles.take(keep)


def cycles_to_steps(cycles: Cycles, step_model: StepModel = StepModel.DEFAULT) -> Steps:
    """Both feet's steps of the detected cycles (two per cycle, see the module docstring).

    Returns
    -------
    Steps
        ``2 C`` steps (minus one per cycle from rest) sorted by time; ``step_len_m`` each
        ``S = a delta_theta + b``.
    """
    c = len(cycles)
    t = np.empty(2 * c)
    t[0::2] = cycles.t_min_s
    t[1::2] = cycles.t_max_s
    d = np.repeat(cycles.delta_pitch_rad, 2)
    keep = np.ones(2 * c, dtype=bool)
    keep[0::2] = ~cycles.from_rest
    t, d = t[keep], d[keep]
    s = np.asarray(step_model.length_m(d), dtype=float).reshape(-1)
    return Steps(t, s, d)
