"""Issue 18: the gait rhythm (imu.gait), the pocket classifier (imu.pocket) and the cross-validation
selection (imu.cv) on synthetic inputs."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import ConfigError
from pocketnav.imu import ImuConfig
from pocketnav.imu.cv import STEP_GRID, STEP_NEIGHBOURS, grid_neighbours, leave_group_out
from pocketnav.imu.gait import adapt_pitch, detect_steps, stride_autocorrelation
from pocketnav.imu.placement import Placement, lowpass
from pocketnav.imu.pocket import classify_pocket

FS = 100.0


def _pitch(amp1_deg: float, amp2_deg: float, f1_hz: float = 0.9, dur_s: float = 40.0, seed: int = 1):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, dur_s, 1.0 / FS) + rng.uniform(-1e-3, 1e-3, int(dur_s * FS))
    t.sort()
    th = (np.radians(amp1_deg) / 2 * np.sin(2 * np.pi * f1_hz * t)
          + np.radians(amp2_deg) / 2 * np.sin(4 * np.pi * f1_hz * t + 0.7))
    return t, th + np.radians(0.3) * rng.standard_normal(t.size)


def test_stride_period_and_half_stride_correlation() -> None:
    t, th = _pitch(30.0, 3.0)
    period, c_full, c_half = stride_autocorrelation(t, th, np.ones(t.size, bool))
    assert period == pytest.approx(1 / 0.9, abs=0.03) and c_full > 0.8 and c_half < -0.5
    t, th = _pitch(6.0, 14.0)  # a back pocket: one bump per step dominates
    period, _, c_half = stride_autocorrelation(t, th, np.ones(t.size, bool))
    assert period == pytest.approx(1 / 0.9, abs=0.03) and c_half > 0.0
    # too short to hold two of the slowest strides
    assert np.isnan(stride_autocorrelation(t[:200], th[:200], np.ones(200, bool))[0])


def test_front_pocket_path_is_unchanged_and_weak_swing_lowers_the_threshold() -> None:
    cfg = ImuConfig()
    t, th = _pitch(30.0, 3.0)
    lp = lowpass(t, th, cfg.pitch_lowpass_hz)
    p, rh = adapt_pitch(t, th, lp, np.zeros(t.size, bool), cfg)
    assert p is lp and not rh.stride_band
    assert rh.min_amplitude_rad == np.radians(cfg.min_pitch_amplitude_deg)
    t, th = _pitch(16.0, 2.0)
    lp = lowpass(t, th, cfg.pitch_lowpass_hz)
    _, rh = adapt_pitch(t, th, lp, np.zeros(t.size, bool), cfg)
    want = max(np.radians(cfg.min_pitch_amplitude_floor_deg), cfg.swing_rel_amplitude * rh.swing_amplitude_rad)
    assert rh.min_amplitude_rad == pytest.approx(want) and rh.min_amplitude_rad < np.radians(10.0)
    off = ImuConfig(swing_rel_amplitude=0.0)
    assert adapt_pitch(t, th, lp, np.zeros(t.size, bool), off)[1].min_amplitude_rad == np.radians(10.0)


def test_stride_band_gives_one_cycle_per_stride() -> None:
    t, th = _pitch(8.0, 14.0, dur_s=60.0)
    still = np.zeros(t.size, bool)
    n_strides = 60.0 * 0.9
    cycles, rh = detect_steps(t, th, still, ImuConfig())
    assert rh.stride_band
    assert abs(len(cycles) - n_strides) <= 2
    assert rh.min_amplitude_rad < np.radians(10.0)  # the stride-band swing is weak


def test_config_checks_the_new_fields() -> None:
    with pytest.raises(ConfigError, match="step_harmonic_min_corr"):
        ImuConfig(step_harmonic_min_corr=1.5)
    with pytest.raises(ConfigError, match="cadence"):
        ImuConfig(cadence_min_steps_per_s=2.5)
    with pytest.raises(ConfigError, match="swing_rel_amplitude"):
        ImuConfig(swing_rel_amplitude=-0.1)


def _rot(axis: np.ndarray, ang: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(ang) * k + (1 - np.cos(ang)) * k @ k


@pytest.mark.parametrize(("name", "screen", "top"), [
    ("front", +1, -1), ("back", -1, -1), ("front_inv", +1, +1), ("back_inv", -1, +1)])
def test_pocket_classifier_on_the_four_placements(name: str, screen: int, top: int) -> None:
    # phone body axes in thigh coordinates (x fwd, y right, z down): screen normal z_b out of the
    # body, tilted 10 deg up the thigh at the front and down it at the back; top y_b up or down
    tilt = np.radians(10.0)
    z_b = np.array([screen * np.cos(tilt), 0.0, -screen * np.sin(tilt)])
    y_b = np.array([screen * np.sin(tilt) * top * -1, 0.0, top * np.cos(tilt)]) * 1.0
    y_b = y_b - np.dot(y_b, z_b) * z_b
    y_b /= np.linalg.norm(y_b)
    x_b = np.cross(y_b, z_b)
    mat_tb = np.column_stack([x_b, y_b, z_b])  # columns: body axes in the thigh frame
    for extra in (0.0, np.radians(20.0)):  # a 20 deg turn of the phone in its own plane
        m = mat_tb @ _rot(np.array([0.0, 0.0, 1.0]), extra)
        got = classify_pocket(Placement(m, 0.5, 100, "gyro"))
        assert got.label == name and got.confidence > 0.5, (name, got)
        flipped = np.diag([-1.0, -1.0, 1.0]) @ m  # the thigh frame's forward sign wrong
        assert classify_pocket(Placement(flipped, 0.5, 100, "gyro")).label == name


def test_pocket_classifier_says_unknown_when_it_cannot_tell() -> None:
    sideways = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # screen along the swing axis
    assert classify_pocket(Placement(sideways, 0.5, 100, "gyro")).label == "unknown"
    flat = np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])  # no tilt of the screen normal
    got = classify_pocket(Placement(flat, 0.5, 100, "gyro"))
    assert got.label == "unknown" and "tilted" in got.reason


def test_leave_group_out_never_lets_a_group_choose_its_own_point() -> None:
    # group A passes only at grid point 1, groups B and C only at point 0
    passed = [[False, True], [False, True], [True, False], [True, False], [True, False]]
    groups = ["A", "A", "B", "C", "C"]
    # A held out: B + C pass at 0; B held out: A and C tie (2 each), grid order; C held out: A
    # (2 at point 1) beats B (1 at point 0). A's own preference (point 1) never decides for A.
    assert leave_group_out(passed, groups) == [0, 0, 0, 1, 1]
    # ties broken by the smaller mean error
    err = [[0.02, 0.01]] * 5
    assert leave_group_out([[True, True]] * 5, groups, err) == [1] * 5
    assert len(STEP_GRID) == 32


def test_leave_group_out_breaks_ties_towards_the_flat_part_of_the_optimum() -> None:
    """One training unit on a 1-D grid of 7 points counts right (<= 3 %) everywhere but at 1, with
    its lowest error, 1.5 %, at 0 and at 4: the passes tie and the points' own errors tie, so the
    old rule took the grid's first point, 0, next to the failure; the flatness (the passes, then
    the errors, averaged over each point and its neighbours on the grid) takes 4, inside the
    stretch where every neighbour passes."""
    err = [[1.5, 9.0, 2.75, 2.5, 1.5, 2.5, 2.75]]
    passed = [[e <= 3.0 for e in err[0]]]
    line = grid_neighbours([7])
    assert line[0] == (0, 1) and line[3] == (2, 3, 4) and line[6] == (5, 6)
    held_out = [[True] * 7]  # the unit being chosen for: its own values never count
    got = leave_group_out(passed + held_out, ["train", "out"], err + [[0.0] * 7], line)
    assert got[1] == 4
    assert leave_group_out(passed + held_out, ["train", "out"], err + [[0.0] * 7])[1] == 0
    with pytest.raises(ValueError, match="7 neighbourhoods for a grid of 32"):
        leave_group_out([[True] * 32], ["a"], neighbours=line)


def test_step_grid_neighbourhoods_are_the_boxes_around_each_point() -> None:
    # 4 amplitudes x 4 floors x 2 cut-offs: a corner has 2 x 2 x 2, an inner point 3 x 3 x 2
    assert len(STEP_NEIGHBOURS) == len(STEP_GRID) == 32
    sizes = sorted({len(v) for v in STEP_NEIGHBOURS})
    assert sizes == [8, 12, 18]
    for i, nb in enumerate(STEP_NEIGHBOURS):
        assert i in nb
        for j in nb:
            a, b = STEP_GRID[i], STEP_GRID[j]
            assert abs(a["swing_rel_amplitude"] - b["swing_rel_amplitude"]) < 0.15
            assert abs(a["min_pitch_amplitude_floor_deg"] - b["min_pitch_amplitude_floor_deg"]) < 1.5


def test_gap_fill_restores_a_cycle_too_weak_for_the_threshold() -> None:
    """A stride-band pitch whose cycles every 5th stride are weaker than the minimum amplitude:
    without the fill each leaves a two-stride gap; the fill restores them, and it does not cross
    a pause (still samples) nor fire on a regular walk."""
    from pocketnav.imu.gait import fill_stride_gaps
    from pocketnav.imu.steps import detect_cycles

    rng = np.random.default_rng(3)
    t = np.arange(0.0, 60.0, 1.0 / FS)
    f1 = 0.9
    k = np.floor(f1 * t + 0.25)  # stride index (cycle from one minimum to the next)
    amp = np.where(k % 5 == 2, 2.0, 9.0)  # deg peak-to-peak
    th = np.radians(amp) / 2 * np.sin(2 * np.pi * f1 * t) + np.radians(0.1) * rng.standard_normal(t.size)
    still = np.zeros(t.size, bool)
    cfg = ImuConfig()
    min_amp = np.radians(6.0)
    c0 = detect_cycles(t, th, still, cfg, min_amp)
    n_weak = int(np.sum((np.arange(1, 54) % 5) == 2))
    assert len(c0) <= 54 - n_weak + 1  # the weak strides are lost
    c1 = fill_stride_gaps(t, th, still, c0, 1 / f1, 0.5 * min_amp, cfg)
    assert abs(len(c1) - 54) <= 1 and np.all(np.diff(c1.t_max_s) < 1.5 / f1)
    assert np.all(c1.delta_pitch_rad > 0.5 * min_amp) and np.all(c1.t_min_s < c1.t_max_s)
    # a pause over the weak stride: the gap is not filled
    st = (t > 20.0) & (t < 22.5)
    c2 = fill_stride_gaps(t, th, st, detect_cycles(t, th, st, cfg, min_amp), 1 / f1, 0.5 * min_amp, cfg)
    assert not np.any((c2.t_max_s > 20.0) & (c2.t_max_s < 22.5))
    # a regular walk: nothing added, the same object back
    th_reg = np.radians(9.0) / 2 * np.sin(2 * np.pi * f1 * t)
    c3 = detect_cycles(t, th_reg, still, cfg, min_amp)
    assert fill_stride_gaps(t, th_reg, still, c3, 1 / f1, 0.5 * min_amp, cfg) is c3
    # through detect_steps: the fill is on in the stride band, off with stride_gap_fill_rel=0
    t2, th2 = _pitch(8.0, 14.0, dur_s=60.0)
    s2 = np.zeros(t2.size, bool)
    on = detect_steps(t2, th2, s2, ImuConfig())[0]
    off = detect_steps(t2, th2, s2, ImuConfig(stride_gap_fill_rel=0.0))[0]
    assert len(on) >= len(off)


def test_the_stride_peak_to_peak_is_scipys_running_max_minus_min():
    """``swing_amplitude`` takes the stride's max and min with numpy's sliding windows; they are
    ``scipy.ndimage``'s ``maximum_filter1d`` / ``minimum_filter1d`` value for value, edges
    included, windows longer than the log as well."""
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    from pocketnav.imu.gait import swing_amplitude

    rng = np.random.default_rng(2)
    for size in (3, 40, 333):
        t = np.arange(size) / 100.0
        x = rng.standard_normal(size).cumsum()
        walking = rng.uniform(size=size) < 0.7
        walking[0] = True
        for period_s in (0.02, 0.37, 1.1, 5.0):
            n = max(int(round(period_s / 0.01)), 2)
            want = np.median((maximum_filter1d(x, n) - minimum_filter1d(x, n))[walking])
            assert swing_amplitude(t, x, walking, period_s) == want, (size, period_s)
