"""Stair steps of the venue step model: the causal barometric stair detector, and the stair
factor and the level-only step constant that calibrate_pdr fits (hand-made walks with known
step lengths)."""

from __future__ import annotations

import numpy as np
import pytest

from pocketnav.records import Landmarks, Orientation, Pressure
from pocketnav.session import Session, new_meta
from pocketnav.venue.build import calibrate_pdr
from pocketnav.venue.walk import STAIR_RATE_HPA_S, STAIR_WINDOW_S, Walk

K_TRUE = 0.5
C_TRUE = np.radians(80.0)
DT = 0.5


def _walk(name: str, legs: list[tuple[float, float, int, float]], ramp: tuple[float, float] | None,
          baro: bool = True) -> Walk:
    """A walk of straight legs ``(length_m, heading_rad, floor, horizontal factor)`` (steps of
    Weinberg factor 1 every ``DT`` s, each ``K_TRUE x factor`` long), a landmark press at each leg's
    end, the pressure falling linearly 0.04 hPa/s over ``ramp`` (times, s)."""
    t, xy, yaw, t_lm, p_lm, fl_lm = [], [np.zeros(2)], [], [0.0], [np.zeros(2)], [legs[0][2]]
    now = 0.0
    for length, head, floor, f in legs:
        n = int(round(length / (K_TRUE * f)))
        for _ in range(n):
            now += DT
            xy.append(xy[-1] + K_TRUE * f * np.array([np.cos(head), np.sin(head)]))
            t.append(now)
            yaw.append(head - C_TRUE)
        t_lm.append(now + 0.1)
        p_lm.append(xy[-1])
        fl_lm.append(floor)
    s = Session(meta=new_meta(name=name))
    lm = np.array(p_lm)
    s.landmarks = Landmarks(np.array(t_lm), lm[:, 0], lm[:, 1])
    to = np.arange(0.0, now + 2.0, 0.1)
    s.orientation = Orientation(to, np.interp(to, t, yaw))
    if baro:
        tp = np.arange(0.0, now + 2.0, 0.2)
        drop = np.zeros(len(tp)) if ramp is None else np.clip(tp - ramp[0], 0.0, ramp[1] - ramp[0])
        p = 1000.0 - 0.04 * drop
        s.pressure = Pressure(tp, p)
    t_a = np.array(t)
    return Walk(name, s, t_a, np.ones(len(t_a)), np.interp(t_a, to, s.orientation.yaw_rad),
                {"placement": "hand"}, np.array(fl_lm, dtype=np.int64))


def test_stair_steps_are_flagged_causally_and_shortened():
    w = _walk("ramp", [(50.0, 0.0, 0, 1.0)], ramp=(20.0, 32.0))  # steps every 0.5 s to 50 s
    st = w.stair_steps()
    t = w.steps_t_s
    assert not st[t <= 20.5].any()  # the step that starts the ramp cannot see it (causal)
    # flagged once the change over the window, ending 0.5 s before the step, passes the rate
    lag = STAIR_RATE_HPA_S * STAIR_WINDOW_S / 0.04
    assert st[(t > 20.5 + lag + 0.1) & (t < 32.0)].all()
    assert not st[t > 32.0 + STAIR_WINDOW_S + 1.0].any()
    _, L1, _ = w.steps_with(K_TRUE, 0.0)
    _, L, _ = w.steps_with(K_TRUE, 0.0, 0.25)
    np.testing.assert_allclose(L, np.where(st, 0.25, 1.0) * L1)
    # no barometer: no stair step
    assert not _walk("flat", [(50.0, 0.0, 0, 1.0)], None, baro=False).stair_steps().any()


def test_calibration_fits_k_on_level_segments_and_the_stair_factor_on_the_stairs():
    level = _walk("level", [(20.0, 0.0, 0, 1.0), (10.0, np.pi / 2, 0, 1.0)], None)
    # 10 m on floor 0, then 4 m (horizontal) of stairs at 0.4 x a level step's length down to -1;
    # the pressure starts falling 3 s before the stairs, so every stair step is flagged
    stairs = _walk("stairs", [(10.0, 0.0, 0, 1.0), (4.0, 0.0, -1, 0.4)], (10.0 - 3.0, 20.0))
    assert stairs.stair_steps()[20:].all()
    cal = calibrate_pdr([level, stairs])
    assert cal["weinberg_k"] == pytest.approx(K_TRUE, rel=1e-6)  # the stair segment left out
    assert cal["stair_factor"] == pytest.approx(0.4, abs=1e-6)
    assert np.degrees(abs(cal["heading_offset_rad"] - C_TRUE)) < 0.1
    # without a floor-changing segment the factor is 1 (nothing to fit it on)
    assert calibrate_pdr([level])["stair_factor"] == 1.0
