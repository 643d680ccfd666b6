"""The pocket block's Butterworth section and zero-phase run (:mod:`pocketnav.imu.iir`) against
scipy's, value for value."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ss

from pocketnav.imu.iir import butter2, sosfiltfilt


@pytest.mark.parametrize("btype", ["low", "high"])
def test_the_design_is_scipys_to_the_bit(btype):
    rng = np.random.default_rng(4)
    for wn in np.concatenate([np.linspace(0.001, 0.999, 3000), rng.uniform(0.0, 1.0, 3000)]):
        np.testing.assert_array_equal(butter2(wn, btype),
                                      ss.butter(2, wn, btype, output="sos"), err_msg=str(wn))


@pytest.mark.parametrize("btype, wn", [("low", 0.06), ("low", 0.9), ("high", 0.3),
                                       ("high", 0.02), ("low", 0.24)])
@pytest.mark.parametrize("padlen", [None, 12, 0])
def test_the_zero_phase_run_is_scipys_to_the_bit(btype, wn, padlen):
    rng = np.random.default_rng(7)
    sos = butter2(wn, btype)
    x2 = rng.standard_normal((700, 3)).cumsum(axis=0)
    np.testing.assert_array_equal(sosfiltfilt(sos, x2, padlen=padlen),
                                  ss.sosfiltfilt(sos, x2, axis=0, padlen=padlen))
    x1 = x2[:, 1].copy()
    np.testing.assert_array_equal(sosfiltfilt(sos, x1, padlen=padlen),
                                  ss.sosfiltfilt(sos, x1, padlen=padlen))


def test_a_run_on_the_pocket_blocks_signals_is_scipys():
    """What the pocket block filters: a log's specific force (m/s^2 around g) and an integrated
    angle, at 50 and 100 Hz."""
    t = np.arange(0.0, 20.0, 0.01)
    f = np.column_stack([9.81 + 2.0 * np.sin(2 * np.pi * 1.8 * t), np.cos(7.0 * t), 0.3 * t])
    for fs, cut, btype in ((100.0, 3.0, "low"), (100.0, 8.0, "high"), (50.0, 15.0, "low")):
        sos = butter2(cut / (0.5 * fs), btype)
        np.testing.assert_array_equal(sosfiltfilt(sos, f), ss.sosfiltfilt(sos, f, axis=0))


def test_bad_arguments_are_refused_as_scipy_refuses_them():
    with pytest.raises(ValueError, match="0 < wn < 1"):
        butter2(1.0)
    with pytest.raises(ValueError, match="btype"):
        butter2(0.2, "band")
    with pytest.raises(ValueError, match="longer than padlen"):
        sosfiltfilt(butter2(0.2), np.zeros(9))
    with pytest.raises(ValueError):
        ss.sosfiltfilt(butter2(0.2), np.zeros(9))
    with pytest.raises(ValueError, match="one normalised second-order section"):
        sosfiltfilt(np.ones((2, 6)), np.zeros(40))
