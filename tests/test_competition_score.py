"""The competition's scoring, against hand-computed cases: the causal rule, the 15 m floor penalty,
MATLAB's (hazen) quantile, the start landmark not scored, and missing estimates counted."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.metrics import competition_score, landmark_errors


def test_causal_rule_takes_the_latest_estimate_at_or_before_the_press() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]])
    # presses at 0 (start, not scored), 1.0 (an estimate at exactly 1.0), 2.5 (the 2.0 one, not 3.0)
    e = landmark_errors(t, xy, None, [0.0, 1.0, 2.5], [[0, 0], [10, 4], [25, 0]])
    np.testing.assert_allclose(e["horizontal_m"], [4.0, 5.0])
    assert e["n_missing"] == 0 and e["t_s"].tolist() == [1.0, 2.5]
    # a future estimate never counts: with the estimate at 2.0 removed (NaN) the 1.0 one is used
    xy2 = xy.copy()
    xy2[2] = np.nan
    e2 = landmark_errors(t, xy2, None, [0.0, 2.5], [[0, 0], [25, 0]])
    np.testing.assert_allclose(e2["horizontal_m"], [15.0])


def test_floor_penalty_is_15_m_per_floor() -> None:
    t = np.array([0.0, 10.0])
    xy = np.array([[0.0, 0.0], [3.0, 4.0]])
    e = landmark_errors(t, xy, [0, -2], [0.0, 10.0], [[0, 0], [0, 0]], [0, 0])
    np.testing.assert_allclose(e["error_m"], [5.0 + 30.0])
    assert e["floor_error"].tolist() == [2.0]
    s = competition_score(e)
    assert s["floor_hit"] == 0.0 and s["p75_m"] == pytest.approx(35.0)
    assert s["cep50_m"] == pytest.approx(5.0)  # horizontal only


def test_hazen_quantile_as_matlab() -> None:
    """MATLAB's quantile of [1 2 3 4] at 0.75 is 3.5: the sorted values sit at (i - 0.5) / n."""
    t = np.arange(5.0)
    xy = np.zeros((5, 2))
    lm = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [4, 0]], dtype=float)
    s = competition_score(landmark_errors(t, xy, None, t, lm))
    assert s["n_points"] == 4  # the start landmark is not scored
    assert s["p75_m"] == pytest.approx(3.5)
    assert s["cep50_m"] == pytest.approx(2.5)
    assert s["cep95_m"] == pytest.approx(4.0)  # clamped at the largest (p > (n - 0.5) / n)
    assert s["p75_m"] != pytest.approx(np.percentile([1, 2, 3, 4], 75))  # numpy's default: 3.25


def test_missing_estimates_are_counted_and_trials_pool() -> None:
    e = landmark_errors([5.0, 6.0], [[0, 0], [1, 0]], None, [0.0, 2.0, 6.0], [[0, 0], [0, 0], [1, 1]])
    assert e["n_missing"] == 1 and np.isnan(e["error_m"][0]) and e["error_m"][1] == 1.0
    other = landmark_errors([0.0], [[0.0, 0.0]], None, [0.0, 1.0], [[0, 0], [0, 3]])
    s = competition_score([e, other])
    assert s["n_points"] == 2 and s["n_missing"] == 1 and s["floor_hit"] == 1.0
    assert s["p75_m"] == pytest.approx(np.percentile([1.0, 3.0], 75, method="hazen"))
    empty = competition_score(landmark_errors([9.0], [[0, 0]], None, [0.0, 1.0], [[0, 0], [0, 0]]))
    assert empty["p75_m"] is None and empty["n_points"] == 0 and empty["n_missing"] == 1


def test_an_empty_pool_and_bad_inputs() -> None:
    s = competition_score([])
    assert s["p75_m"] is None and s["n_points"] == 0 and s["n_missing"] == 0
    with pytest.raises(ValueError, match="non-decreasing"):
        landmark_errors([2.0, 1.0], [[0, 0], [1, 1]], None, [0.0, 3.0], [[0, 0], [0, 0]])
    with pytest.raises(ValueError, match="one per position"):
        landmark_errors([1.0, 2.0], [[0, 0]], None, [0.0, 3.0], [[0, 0], [0, 0]])


def test_a_floor_below_counts_as_much_as_a_floor_above() -> None:
    t = np.array([0.0, 1.0, 2.0])
    xy = np.zeros((3, 2))
    e = landmark_errors(t, xy, [0, 1, -1], t, np.zeros((3, 2)), [0, 0, 0])
    assert e["floor_error"].tolist() == [1.0, 1.0] and e["error_m"].tolist() == [15.0, 15.0]


def test_floors_compare_as_levels_and_equal_times_are_allowed() -> None:
    """A landmark on floor -2 estimated on floor -2 is a hit (not 4 floors off); two estimates at
    the same time are legal (non-decreasing), the later row wins."""
    t = np.array([0.0, 1.0, 1.0])
    xy = np.array([[0.0, 0.0], [9.0, 9.0], [3.0, 4.0]])
    e = landmark_errors(t, xy, [-2, -2, -2], [0.0, 1.0], np.zeros((2, 2)), [-2, -2])
    assert e["floor_error"].tolist() == [0.0] and e["error_m"].tolist() == [5.0]
    assert competition_score(e)["floor_hit"] == 1.0
