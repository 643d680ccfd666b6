"""IMU block benchmarks: the attitude UKF against filterpy, one hour of data, compile cache.

1. ``bench_ukf_vs_filterpy``: per-sample time of the compiled batch UKF
   (:func:`pocketnav.imu.attitude.estimate_attitude`) against filterpy's
   ``UnscentedKalmanFilter`` + ``MerweScaledSigmaPoints`` running the same model (same sigma-point
   parameters, Q and R per step) on a slice of the same data, in the same run. Target >= 100x.
2. ``bench_attitude_hour``: one hour of 100 Hz data (360 000 samples) through
   ``estimate_attitude`` after compilation; target <= 1 s on one core, measured as the process's
   CPU time (the call is single-threaded; on a shared machine wall time also counts the waits for
   a core, so it is reported too, with the load average). Baseline: the streaming class
   :class:`pocketnav.imu.attitude_stream.AttitudeUkf` (Python loop over the same compiled steps) on a
   1-minute slice, scaled to the hour.
3. ``bench_attitude_compile_cache``: import + first call of ``estimate_attitude`` in a fresh
   Python process, twice (both reported): the second process must load the numba cache instead
   of compiling. Baseline: the same measurement with a private empty ``NUMBA_CACHE_DIR``, i.e. a
   forced compile.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from pocketnav.frames import GRAVITY_MPS2
from pocketnav.imu.attitude import AttitudeConfig, estimate_attitude, initial_state
from pocketnav.imu.attitude_stream import AttitudeUkf
from pocketnav.imu.reference import run_filterpy_attitude
from pocketnav.records import ImuLog

from run import best_of


def synthetic_imu(duration_s: float, seed: int = 0, fs_hz: float = 100.0) -> ImuLog:
    """A swinging-thigh-like IMU signal (for timing: plausible magnitudes, jittered clock)."""
    rng = np.random.default_rng(seed)
    n = int(duration_s * fs_hz)
    t = np.cumsum(np.clip(1.0 / fs_hz + rng.normal(0.0, 0.001, n), 0.002, None))
    w = 2 * np.pi * 0.9
    th = 0.1 + 0.35 * np.sin(w * t)
    phi = 0.05 + 0.1 * np.sin(w * t + 1.0)
    f = GRAVITY_MPS2 * np.stack([-np.sin(th), np.sin(phi) * np.cos(th), np.cos(phi) * np.cos(th)], 1)
    f += rng.normal(0.0, 1.0, f.shape)  # the thigh's own acceleration, roughly
    gyr = np.stack([0.1 * w * np.cos(w * t + 1.0), 0.35 * w * np.cos(w * t), 0.05 * np.sin(0.05 * t)], 1)
    gyr += rng.normal(0.0, 0.002, gyr.shape) + np.array([0.005, -0.004, 0.003])
    return ImuLog(t, f, gyr)


def bench_ukf_vs_filterpy() -> dict:
    """Same model: ``bias_learning="always"`` is the plain UKF that filterpy runs (the default
    "still" mode's Schmidt update is timed too, as ``ours_default_s``)."""
    cfg = AttitudeConfig(init_window_s=0.0, bias_learning="always")
    default = AttitudeConfig(init_window_s=0.0)
    imu = synthetic_imu(600.0, seed=1)
    small = imu.slice_time(0.0, 10.0)  # 1000 samples for filterpy (~1 ms each)
    estimate_attitude(small, cfg)  # compile / load cache
    ours = best_of(lambda: estimate_attitude(imu, cfg), repeat=5) / len(imu)
    ours_default = best_of(lambda: estimate_attitude(imu, default), repeat=5) / len(imu)
    x0, P0 = initial_state(small.acc_b_mps2[:1], cfg)

    def ref() -> np.ndarray:
        return run_filterpy_attitude(small, cfg, x0, P0, len(small))[0]

    base = best_of(ref, repeat=2) / len(small)
    x_ref = ref()
    a = estimate_attitude(small, cfg)
    agree = float(np.max(np.abs(np.c_[a.yaw_unwrapped_rad, a.bias_radps] - x_ref[:, 2:])))
    return {"name": "imu.attitude_ukf_per_sample", "ours_s": ours,
            "baseline": "filterpy UKF, same model", "baseline_s": base, "target": ">= 100x",
            "met": base / ours >= 100.0, "samples_ours": len(imu), "samples_baseline": len(small),
            "max_abs_diff_vs_filterpy": agree, "ours_default_s": ours_default}


def _best_cpu(fn, repeat: int = 3) -> float:
    """Best CPU time (this process, s) of ``repeat`` calls: "on one core" even on a shared machine."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def bench_attitude_hour() -> dict:
    cfg = AttitudeConfig()
    imu = synthetic_imu(3600.0, seed=2)
    estimate_attitude(imu.slice_time(0.0, 5.0), cfg)
    wall = best_of(lambda: estimate_attitude(imu, cfg), repeat=3)
    ours = _best_cpu(lambda: estimate_attitude(imu, cfg), repeat=3)
    minute = imu.slice_time(0.0, 60.0)

    def stream() -> None:
        ukf = AttitudeUkf(cfg)
        for t, f, w in zip(minute.t_s, minute.acc_b_mps2, minute.gyr_b_radps, strict=True):
            ukf.push(t, f, w)

    base = _best_cpu(stream, repeat=2) * (len(imu) / len(minute))
    return {"name": "imu.attitude_1h_100hz", "ours_s": ours,
            "baseline": "AttitudeUkf.push loop (1 min, scaled)", "baseline_s": base,
            "target": "<= 1 s", "met": ours <= 1.0, "samples": len(imu), "timing": "CPU time",
            "wall_s": wall, "load_avg_1min": os.getloadavg()[0]}


_CHILD = (
    "import time; t0 = time.perf_counter(); "
    "import numpy as np; from pocketnav.records import ImuLog; "
    "from pocketnav.imu.attitude import estimate_attitude; "
    "t = np.arange(200) * 0.01; f = np.tile([0.0, 0.0, 9.81], (200, 1)); "
    "estimate_attitude(ImuLog(t, f, np.zeros((200, 3)))); print(time.perf_counter() - t0)"
)


def _child_time(env: dict[str, str]) -> float:
    out = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True,
                         check=True)
    return float(out.stdout.strip().splitlines()[-1])


def bench_attitude_compile_cache() -> dict:
    env = dict(os.environ)
    first = _child_time(env)  # may compile (writes the cache) or already load it
    second = _child_time(env)  # must load the cache
    with tempfile.TemporaryDirectory() as d:
        cold = dict(env, NUMBA_CACHE_DIR=d)
        forced = _child_time(cold)  # empty private cache: a real compile
    return {"name": "imu.attitude_import_first_call", "ours_s": second,
            "baseline": "same, empty numba cache (compile)", "baseline_s": forced,
            "target": "2nd process << compile", "met": second < 0.25 * forced,
            "first_process_s": first, "second_process_s": second, "forced_compile_s": forced}


def bench_imu_block_hour() -> dict:
    """One hour of 100 Hz data through the whole IMU block (:func:`pocketnav.imu.run_imu`:
    placement, attitude UKF, step detection, PDR) after compilation; target <= 1 s. Baseline: the
    same call with the compiled step-detection and PDR loops replaced by their interpreted Python
    (``.py_func``), in the same run."""
    from pocketnav.imu import pdr as _pdr
    from pocketnav.imu import run_imu
    from pocketnav.imu import steps as _steps

    imu = synthetic_imu(3600.0, seed=3)
    res = run_imu(imu, (0.0, 0.0, 0.0))  # compile / load the cache
    ours = best_of(lambda: run_imu(imu, (0.0, 0.0, 0.0)), repeat=3)
    k_det, k_pdr = _steps.detect_cycles_kernel, _pdr.pdr_kernel
    try:
        _steps.detect_cycles_kernel = k_det.py_func
        _pdr.pdr_kernel = k_pdr.py_func
        base = best_of(lambda: run_imu(imu, (0.0, 0.0, 0.0)), repeat=1)
    finally:
        _steps.detect_cycles_kernel, _pdr.pdr_kernel = k_det, k_pdr
    return {"name": "imu.block_1h_100hz", "ours_s": ours,
            "baseline": "same, step/PDR loops interpreted", "baseline_s": base,
            "target": "<= 1 s", "met": ours <= 1.0, "n_samples": len(imu), "n_steps": len(res.steps)}


BENCHMARKS = [bench_ukf_vs_filterpy, bench_attitude_hour, bench_attitude_compile_cache,
              bench_imu_block_hour]
