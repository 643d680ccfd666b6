"""The replica's landmark protocol (issue 13): spacing, two-press pauses, turn-arounds, and the
statistics of landmark-referenced walks (``sim.walks``) that the real walks are measured with."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pocketnav.reference import reference_positions, truth_positions
from pocketnav.sim import REPLICA, load_scenario, simulate_session
from pocketnav.sim.engine import component_rng
from pocketnav.sim.geometry import UTURN_WIDTH_M, build_path
from pocketnav.sim.walker import simulate_motion
from pocketnav.sim.walks import cadence_variability, landmark_walk_statistics

PATHS = ("path1", "path2", "path3")


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(REPLICA)


def _ref_p90(s) -> float:
    lm = s.landmarks
    te = np.arange(np.ceil(lm.t_s[0]), lm.t_s[-1], 1.0)
    d = reference_positions(lm, te) - truth_positions(s.truth, te)
    return float(np.percentile(np.hypot(d[:, 0], d[:, 1]), 90))


@pytest.mark.parametrize("seed", [20161116, 20161121])
def test_landmark_reference_p90_below_1_5_m(scenario, seed):
    """The issue's Must show: the landmark reference's own p90 against the truth < 1.5 m on every
    path (the default seed and a held-out one; scripts/real_walks.py --seeds 20 gives at most
    1.47 / 1.35 / 1.40 m over 20 seeds). Before issue 13 (landmarks only at the turns, 20-81 m
    apart, press sigma 0.25 s): 1.10 / 2.23 / 2.26 m on the default seed, 4.1 / 4.4 m on others."""
    for p in PATHS:
        assert _ref_p90(simulate_session(scenario, p, seed)) < 1.5, p


def test_landmarks_at_every_turn_and_at_most_the_spacing_apart(scenario):
    s = simulate_session(scenario, "path2", 3)
    lm = s.landmarks
    xy = np.column_stack([lm.x_m, lm.y_m])
    walk = scenario.path("path2")
    for wp in walk.xy_m:  # every waypoint (start, turns, end) is a landmark
        assert np.min(np.hypot(*(xy - wp).T)) < 1e-9
    # consecutive landmarks: the walked distance between their passages is at most the spacing
    tr = s.truth
    dist = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(tr.x_m), np.diff(tr.y_m)))])
    walked = np.diff(np.interp(lm.t_s - scenario.walker.landmark_delay_s, tr.t_s, dist))
    assert np.max(walked) < scenario.walker.landmark_spacing_max_m + 1.0
    assert len(lm) > 2 * len(walk.xy_m) - 2  # the long corridors got extra landmarks


def test_two_press_pauses(scenario):
    """With ``stop_two_presses_prob = 1`` every pause at a landmark is pressed on arrival and on
    leaving: the statistics see each as a dwell, and the reference error during the pauses
    vanishes (the reference stands still with the walker)."""
    w = dataclasses.replace(scenario.walker, stop_prob=1.0, stop_min_s=3.0, stop_max_s=3.0,
                            stop_two_presses_prob=1.0, landmark_sigma_s=0.0, landmark_delay_s=0.0)
    walk = scenario.path("path3")
    m = simulate_motion(w, walk, component_rng(1, "t"))
    n_turns = len(walk.xy_m) - 2
    st = landmark_walk_statistics(m.landmark_t_s, m.landmark_xy_m, m.step_t_s)
    assert len(st["dwell_s"]) == n_turns
    assert np.allclose(st["dwell_s"], 3.0, atol=0.01)
    once = dataclasses.replace(w, stop_two_presses_prob=0.0)
    m1 = simulate_motion(once, walk, component_rng(1, "t"))
    assert len(m1.landmark_t_s) == len(m.landmark_t_s) - n_turns


def test_turnaround_is_two_half_turns():
    """A 180 deg turn is walked as two 90 deg half turns ``UTURN_WIDTH_M`` apart, centred on the
    waypoint: the heading turns by pi and the walker passes within half that width of it."""
    g = build_path(np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 0.0]]), 0.9)
    s = np.linspace(0.0, g.length_m, 20001)
    x, y, h = g.at(s)
    # the legs run to / from the half turns' points, half the width either side of the line
    tilt = np.arctan2(0.5 * UTURN_WIDTH_M, 10.0)
    assert h[0] == pytest.approx(-tilt, abs=1e-9)
    assert h[-1] - h[0] == pytest.approx(np.pi + 2.0 * tilt, abs=1e-9)
    xw, yw, _ = g.at(np.array([g.waypoint_s_m[1]]))
    assert np.hypot(xw[0] - 10.0, yw[0]) < 0.5 * UTURN_WIDTH_M + 1e-9
    assert abs(g.length_m - 20.0) < UTURN_WIDTH_M  # 10 m out and 10 m back, up to the turn
    assert np.all(np.abs(np.diff(h)) < 1e-2)  # continuous heading


def test_step_timing_error_is_zero_at_constant_cadence_and_grows_with_a_pause():
    """Exact cases of the step-timing proxy: a constant cadence between two presses gives a
    constant-speed walk (error at most half a step), a 4 s pause in the middle of a 20 s / 20 m
    segment puts the reference 2 m off at the pause's start."""
    t = np.array([0.0, 20.0])
    xy = np.array([[0.0, 0.0], [20.0, 0.0]])
    steps = np.arange(0.25, 20.0, 0.5)
    st = landmark_walk_statistics(t, xy, steps)
    assert np.max(st["step_timing_error_m"]) <= 0.5 * 20.0 / len(steps) + 1e-9
    assert st["segment_speed_mps"][0] == pytest.approx(1.0)
    assert st["segment_cadence_hz"][0] == pytest.approx(2.0)
    paused = np.concatenate([np.arange(0.25, 8.0, 0.5), np.arange(12.25, 20.0, 0.5)])
    st = landmark_walk_statistics(t, xy, paused)
    assert np.max(st["step_timing_error_m"]) == pytest.approx(2.0, abs=0.35)
    assert len(st["pause_s"]) == 1 and st["pause_kind"][0] == "mid_segment"


def test_turns_and_press_offset_against_the_heading():
    """An L-shaped walk with a 90 deg turn: the turn angle, and a press 0.3 s after the heading's
    half-way time gives a press offset of 0.3 s."""
    t = np.array([0.0, 10.3, 20.0])
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    yt = np.arange(0.0, 20.0, 0.01)
    yaw = 0.5 * np.pi * np.clip((yt - 9.5) / 1.0, 0.0, 1.0)  # half way at 10.0 s
    st = landmark_walk_statistics(t, xy, np.arange(0.2, 20.0, 0.5), yt, yaw)
    assert st["turn_deg"] == pytest.approx([90.0])
    assert st["press_offset_s"] == pytest.approx([0.3], abs=0.02)


def test_cadence_variability_sees_white_and_slow_parts():
    rng = np.random.default_rng(0)
    n = 4000
    white = 0.5 * np.exp(0.05 * rng.standard_normal(n))
    c = cadence_variability(np.cumsum(white))
    assert c["sd_log_interval"] == pytest.approx(0.05, rel=0.1)
    assert np.all(np.abs(c["acf"]) < 0.1)
    slow = 0.5 * np.exp(0.1 * np.sin(np.arange(n) / 50.0))
    c = cadence_variability(np.cumsum(slow))
    assert c["acf"][0] > 0.9
