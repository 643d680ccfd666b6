"""The step headings of a venue's step model (``pocketnav.venue.steps``): the straight-walking
mask and the heading arbiter between the gyro heading with and without its hand-over to the yaw
(issue 12), against hand-worked cases; carried from call to call (the live tracker's final steps)
it gives the one call's headings bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.venue.steps import (
    ARBITER_STATE,
    arbiter_state,
    arbitrate_heading,
    straight_steps,
)

AXES = [0.0, np.pi / 2]  # corridors along x and y
DEG = np.pi / 180.0


def test_identical_candidates_and_no_directions_give_the_first():
    a = np.radians([0, 1, 2, 90, 91, 92, 180, 181])
    out, st = arbitrate_heading(a, a.copy(), AXES, 30.0)
    np.testing.assert_array_equal(out, a)
    assert st.shape == (ARBITER_STATE,)
    b = a + 0.3
    np.testing.assert_array_equal(arbitrate_heading(a, b, [], 30.0)[0], a)  # no directions
    np.testing.assert_array_equal(arbitrate_heading(a, b, AXES, 0.0)[0], a)  # switched off


def test_the_candidate_nearer_the_axes_takes_over_after_one_straight_step():
    # a walks 20 deg off the x axis, b along it; both straight from the third step on
    a = np.full(8, 20 * DEG)
    b = np.zeros(8)
    out = arbitrate_heading(a, b, AXES, 30.0)[0]
    # steps 0-2: no straight step before them (straight_steps needs 3): a; from step 3 on the
    # mean over the steps before is 20 deg for a and 0 for b: b
    np.testing.assert_array_equal(out, np.concatenate([a[:3], b[3:]]))


def test_the_mean_is_exponentially_weighted_with_the_half_life_in_straight_steps():
    # a is on the axis for 10 straight steps, then 30 deg off; b 10 deg off throughout
    n = 40
    a = np.where(np.arange(n) < 12, 0.0, 30 * DEG)
    b = np.full(n, 10 * DEG)
    for half in (2.0, 30.0):
        out = arbitrate_heading(a, b, AXES, half)[0]
        # a's misalignment after its turn, by hand: its straight steps are 2-11 (0 deg), then
        # (after the 30 deg jump breaks straightness for two steps) 14 on (30 deg)
        sa = straight_steps(a)
        assert not sa[12] and not sa[13] and sa[14]
        q = 0.5 ** (1.0 / half)
        acc = w = 0.0
        want = []
        for k in range(n):
            want.append(b[k] if w > 0 and 10 * DEG < acc / w else a[k])
            if sa[k]:
                acc, w = q * acc + (30 * DEG if a[k] else 0.0), q * w + 1.0
        np.testing.assert_allclose(out, want, rtol=0, atol=0)
    # with a short memory b takes over sooner than with a long one
    first = [int(np.argmax(arbitrate_heading(a, b, AXES, h)[0] == b)) for h in (2.0, 30.0)]
    assert first[0] < first[1]


def test_directions_count_both_ways_and_modulo_180_deg():
    a = np.full(6, np.pi + 15 * DEG)   # 15 deg off the x axis walked the other way
    b = np.full(6, -np.pi / 2 + 5 * DEG)  # 5 deg off the y axis walked south
    out = arbitrate_heading(a, b, AXES, 30.0)[0]
    np.testing.assert_array_equal(out[3:], b[3:])


@pytest.mark.parametrize("cuts", [(1,), (2, 5), (3, 4, 10, 17), tuple(range(1, 30))])
def test_carried_from_call_to_call_it_is_the_one_call(cuts):
    rng = np.random.default_rng(7)
    n = 30
    a = np.cumsum(rng.normal(0, 4 * DEG, n))
    b = a + np.where(np.arange(n) > 8, 25 * DEG, 0.0) + rng.normal(0, 2 * DEG, n)
    want, want_st = arbitrate_heading(a, b, AXES, 5.0)
    got, st = [], arbiter_state()
    for lo, hi in zip((0, *cuts), (*cuts, n), strict=True):
        part, st = arbitrate_heading(a[lo:hi], b[lo:hi], AXES, 5.0, st)
        got.append(part)
    np.testing.assert_array_equal(np.concatenate(got), want)
    np.testing.assert_array_equal(st, want_st)
