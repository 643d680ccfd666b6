"""The reference positions: one implementation for evaluation, calibration and tuning."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.records import Landmarks, Trajectory
from pocketnav.reference import best_positions, reference_positions, truth_positions
from pocketnav.session import Session


def test_truth_is_interpolated_and_undefined_outside_its_span() -> None:
    t = np.array([0.0, 10.0, 20.0])
    tr = Trajectory(t, np.array([0.0, 10.0, 10.0]), np.array([0.0, 0.0, 5.0]), "truth",
                    heading_rad=np.zeros(3))
    p = truth_positions(tr, [-1.0, 5.0, 15.0, 20.0, 21.0])
    np.testing.assert_array_equal(p[1:4], [[5.0, 0.0], [10.0, 2.5], [10.0, 5.0]])
    assert np.isnan(p[0]).all() and np.isnan(p[4]).all()


def test_best_positions_prefers_the_truth_then_the_landmarks() -> None:
    t = np.array([0.0, 10.0])
    truth = Trajectory(t, np.array([0.0, 10.0]), np.zeros(2), "truth", heading_rad=np.zeros(2))
    lm = Landmarks(t, np.array([0.0, 0.0]), np.array([0.0, 10.0]))
    xy, src = best_positions(Session(meta={}, truth=truth, landmarks=lm), [5.0])
    assert src == "truth" and xy.tolist() == [[5.0, 0.0]]
    xy, src = best_positions(Session(meta={}, landmarks=lm), [5.0])
    assert src == "landmark reference" and xy.tolist() == [[0.0, 5.0]]
    np.testing.assert_array_equal(xy, reference_positions(lm, [5.0]))
    with pytest.raises(InputError, match="tuning needs a session with ground truth"):
        best_positions(Session(meta={}, landmarks=Landmarks([1.0], [0.0], [0.0])), [1.0], "tuning")


def test_step_reference_holds_through_a_pause_and_falls_back_without_steps():
    from pocketnav.reference import reference_positions, step_reference_positions

    lm = Landmarks([0.0, 20.0], [0.0, 10.0], [0.0, 0.0])
    steps = np.arange(1.0, 11.0)  # ten steps in the first 10 s, then a 10 s pause, then the press
    t = np.array([0.0, 5.0, 10.0, 15.0, 19.9, 20.0])
    got = step_reference_positions(lm, steps, t)
    np.testing.assert_allclose(got[:, 0], [0.0, 5.0, 10.0, 10.0, 10.0, 10.0])
    np.testing.assert_allclose(got[:, 1], 0.0)
    # constant speed would put the walker half way at 10 s
    assert reference_positions(lm, [10.0])[0, 0] == 5.0
    # no steps in the segment: constant speed; outside the presses: NaN
    np.testing.assert_allclose(step_reference_positions(lm, [], [10.0]), [[5.0, 0.0]])
    assert np.isnan(step_reference_positions(lm, steps, [-1.0, 21.0])).all()
