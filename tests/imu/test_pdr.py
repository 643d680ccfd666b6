"""PDR track, per-epoch speed / heading on irregular clocks, start pose."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_placement import PLACEMENTS, synth_walk

from pocketnav.errors import InputError
from pocketnav.imu import StepModel, run_imu, start_pose_of
from pocketnav.imu._kernels import pdr_kernel
from pocketnav.imu.pdr import speed_heading_from_track
from pocketnav.records import ImuLog, Landmarks, Trajectory
from pocketnav.session import Session, new_meta


def _track(t_step: np.ndarray, len_m: np.ndarray, psi: np.ndarray, t0: float, t_end: float) -> Trajectory:
    t, x, y, h, st = pdr_kernel(t_step, len_m, psi, 0.0, 0.0, 0.0, t0, t_end, 0.5, 1.5)
    return Trajectory(t, x, y, "imu", heading_rad=h, extra={"is_step": st})


@pytest.mark.parametrize("clock", ["regular", "jitter", "drift", "gaps"])
def test_speed_is_unbiased_on_irregular_clocks(clock: str) -> None:
    """Steps happen at true times 0.55 s apart (1.3 m/s); the IMU clock only decides which sample
    time stamps them. The epoch speed must average to the truth whatever the clock does."""
    rng = np.random.default_rng(20)
    n = 300 * 100
    dt = np.full(n, 0.01)
    if clock == "jitter":
        dt = np.abs(dt + rng.normal(0, 0.003, n)) + 1e-4
    elif clock == "drift":
        dt = dt * (1 + 0.1 * np.sin(np.arange(n) / 5000.0))
    elif clock == "gaps":
        g = rng.choice(n, 60, replace=False)
        dt[g] += rng.uniform(0.05, 0.3, 60)
    t_imu = np.cumsum(dt)
    true_step_t = np.arange(5.0, t_imu[-1] - 5.0, 0.55)
    # each step is stamped with the first IMU sample at or after it (the detector's resolution)
    t_step = t_imu[np.searchsorted(t_imu, true_step_t)]
    len_m = np.full(t_step.size, 1.3 * 0.55)
    tr = _track(t_step, len_m, np.zeros(t_step.size), t_imu[0], t_imu[-1])
    te = np.arange(7.0, t_step[-1] - 1.0, 1.0)
    v, h = speed_heading_from_track(tr, te, 1.5)
    assert np.mean(v) == pytest.approx(1.3, rel=0.01)
    assert np.median(v) == pytest.approx(1.3, rel=0.03)
    assert np.all(h == 0.0)


def test_speed_drops_to_zero_when_standing_and_is_zero_before_the_first_step() -> None:
    t_step = np.concatenate([np.arange(10.0, 20.0, 0.5), np.arange(40.0, 50.0, 0.5)])
    tr = _track(t_step, np.full(t_step.size, 0.7), np.zeros(t_step.size), 0.0, 60.0)
    te = np.arange(1.0, 60.0, 1.0)
    v, _ = speed_heading_from_track(tr, te, 1.5)
    assert np.all(v[te < 10.0] == 0.0)
    assert np.all(v[(te > 22.0) & (te < 39.0)] == 0.0)
    assert np.all(v[te > 52.0] == 0.0)
    walking = ((te > 11) & (te < 19.5)) | ((te > 41) & (te < 49.5))
    np.testing.assert_allclose(v[walking], 1.4, rtol=1e-9)


def test_speed_heading_rejects_bad_epochs() -> None:
    tr = _track(np.array([1.0, 2.0]), np.array([0.7, 0.7]), np.zeros(2), 0.0, 3.0)
    with pytest.raises(InputError):
        speed_heading_from_track(tr, np.array([2.0, 1.0]), 1.5)


def test_run_imu_track_straight_then_left_turn() -> None:
    rng = np.random.default_rng(21)

    def rate(t):  # noqa: ANN001, ANN202 - 90 deg left turn spread over 4 s in mid-walk
        return np.where((t > 18.0) & (t < 22.0), (math.pi / 2) / 4.0, 0.0)

    imu, truth = synth_walk(PLACEMENTS["front"], rng, walk_s=40.0, turn_rate_radps=rate)
    res = run_imu(imu, (10.0, 20.0, 0.0), StepModel(0.8, 0.15))
    tr = res.track
    assert (tr.x_m[0], tr.y_m[0], tr.heading_rad[0]) == (10.0, 20.0, 0.0)
    step = tr.extra["is_step"] == 1
    assert step.sum() == len(res.steps)
    d = np.hypot(np.diff(tr.x_m), np.diff(tr.y_m))
    assert d.sum() == pytest.approx(res.distance_m)
    # first leg along +x, second along +y (counter-clockwise = left turn)
    first = step & (tr.t_s < 16.0)
    last = step & (tr.t_s > 25.0) & (tr.t_s < 40.0)
    assert np.degrees(np.abs(tr.heading_rad[first])).max() < 4.0
    assert np.degrees(tr.heading_rad[last]).mean() == pytest.approx(90.0, abs=5.0)
    # position_at interpolates and holds at the ends
    p = res.position_at(np.array([imu.t_s[0] - 10.0, tr.t_s[5], 1e9]))
    np.testing.assert_allclose(p[0], [10.0, 20.0])
    np.testing.assert_allclose(p[1], [tr.x_m[5], tr.y_m[5]])
    np.testing.assert_allclose(p[2], [tr.x_m[-1], tr.y_m[-1]])
    v, h = res.speed_heading(np.arange(imu.t_s[0] + 1.0, imu.t_s[-1], 1.0))
    assert np.all(v >= 0) and np.all(np.isfinite(h))


def test_run_imu_rejects_bad_input() -> None:
    rng = np.random.default_rng(22)
    imu, _ = synth_walk(PLACEMENTS["front"], rng, walk_s=10.0)
    with pytest.raises(InputError, match="start_pose"):
        run_imu(imu, (0.0, float("nan"), 0.0))
    with pytest.raises(InputError, match="start_pose"):
        run_imu(imu, "here")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="ImuLog"):
        run_imu(np.zeros((10, 3)), (0.0, 0.0, 0.0))  # type: ignore[arg-type]


def _session(imu: ImuLog | None = None, landmarks: Landmarks | None = None, start=None) -> Session:  # noqa: ANN001
    sp = None if start is None else {"x_m": start[0], "y_m": start[1], "heading_rad": start[2]}
    return Session(meta=new_meta(start_pose=sp, name="synthetic"), imu=imu, landmarks=landmarks)


def test_start_pose_of() -> None:
    assert start_pose_of(_session(start=(1.0, 2.0, 0.5))) == (1.0, 2.0, 0.5)
    lm = Landmarks(np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, 4.0]), np.array([0.0, 0.0, 3.0]))
    x, y, h = start_pose_of(_session(landmarks=lm))
    assert (x, y) == (0.0, 0.0) and h == pytest.approx(math.atan2(3.0, 4.0))
    with pytest.raises(InputError, match="start pose"):
        start_pose_of(_session())
