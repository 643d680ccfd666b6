"""The stride-to-stride heading (``ImuConfig.heading_source="stride"``) against the UKF's yaw.

    PYTHONPATH=src OMP_NUM_THREADS=1 .venv/bin/python scripts/imu_stride_heading.py \
        [synth] [replica] [gaps] [cost] [real] [--seeds 20161116 20161117 20161118 20161119] [--data ../shared/data]

Prints (docs/imu_attitude.md, "The stride-to-stride heading"):

- ``synth``: the synthetic swinging thigh of ``tests/imu/test_attitude.py`` (180 s, gaps of 0.4 s
  and 2 s), with its gyro bias and with none: the yaw error at the end for the UKF, the ``"tilt"``
  heading and the stride heading, the vertical-bias drift it should equal, and the heading's cost
  per sample (compiled, after the first call);
- ``replica``: per seed of the paper replica (``pocketnav.sim``, the scenario's walks simulated
  with that seed, the step model fitted on its calibration walk), for each heading source, the
  PDR heading error minus the simulator's true gyro drift at the steps (RMS per walk), the
  heading-slope gap of ``tests/imu/test_pdr_replica.py`` (sum over the 4 walks of |error slope -
  true slope| over the sum of |true slope|, must be < 0.5) and the pooled least-squares gain of the
  heading error on the true drift (the statistic of ``tests/imu/test_attitude_replica.py``, taken
  at the PDR's steps; must be 1 +- 0.5);
- ``gaps``: how to integrate a sampling gap inside a stride. On 150 gap-free strides of the
  synthetic thigh (periodic, zero bias) and of the replica's path2 (seed 20161116), 0.25 s of
  samples are removed at a random place inside the stride (seeded); the stride's heading change
  is compared with the one from all samples, for two rules: the held rate over
  ``gap_threshold_s`` (the UKF's) and the held rate over the whole gap (the gait-template rule was
  measured at commit 04e3050 of this script, see docs/imu_attitude.md);
- ``cost``: the CPU time of the first call in a fresh process with an empty ``NUMBA_CACHE_DIR``
  (the kernels compiled) and with that cache filled (loaded), beside a trivial ``@njit`` function
  compiled in a fresh process (numba's own start-up);
- ``real``: ``sp_sw_har``'s TURNING checks (180 +- 45 deg, as ``pocketnav validate --dataset
  sp_sw_har``) per placement for each heading source.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pocketnav.imu import ImuConfig, fit_step_model, run_imu, start_pose_of
from pocketnav.imu.attitude import estimate_attitude
from pocketnav.imu.gait import detect_steps
from pocketnav.imu.pdr import HEADING_WINDOW_S, centred_mean, tilt_heading
from pocketnav.imu.stride_heading import stride_heading

SOURCES = ("ukf", "tilt", "stride")
WALKS = ("calibration", "path1", "path2", "path3")
REPO = Path(__file__).resolve().parents[1]


def synth() -> None:
    sys.path.insert(0, str(REPO / "tests" / "imu"))
    from test_attitude import _WALK_BIAS_RADPS, DEG, c_lb, synth_walk  # type: ignore[import-not-found]

    for bias in (tuple(float(b) for b in _WALK_BIAS_RADPS), (0.0, 0.0, 0.0)):
        imu, tr = synth_walk(180.0, 7, gaps=[(60.0, 0.4), (120.0, 2.0)], bias_radps=bias)
        att = estimate_attitude(imu)
        cyc, _ = detect_steps(att.t_s, att.pitch_rad, np.zeros(len(imu), bool), ImuConfig())
        args = (imu.t_s, imu.gyr_b_radps, att.bias_radps, att.roll_rad, att.pitch_rad, cyc.i_max)
        h, used = stride_heading(*args)
        reps = 20
        t0 = time.process_time()
        for _ in range(reps):
            stride_heading(*args)
        us = (time.process_time() - t0) / reps / len(imu) * 1e6
        tilt = tilt_heading(imu.t_s, imu.gyr_b_radps, att.roll_rad, att.pitch_rad)
        true = tr["yaw_rad"] - tr["yaw_rad"][0]
        c = c_lb(tr["roll_rad"], tr["pitch_rad"], tr["yaw_rad"])
        dt = np.diff(imu.t_s, prepend=imu.t_s[0])
        dt[dt > 0.1] = 0.0
        drift = float(np.sum((c @ np.asarray(bias))[:, 2] * dt)) / DEG
        ends = {n: float((y[-1] - true[-1]) / DEG) for n, y in
                (("ukf", att.yaw_unwrapped_rad), ("tilt", tilt), ("stride", h))}
        print(f"synthetic, bias {bias} rad/s: yaw error after {imu.t_s[-1] - imu.t_s[0]:.0f} s "
              + ", ".join(f"{n} {v:.1f}" for n, v in ends.items())
              + f" deg; vertical-bias drift {drift:.1f} deg; {used}/{len(cyc) - 1} strides used; "
              f"stride heading {us:.3f} us/sample (CPU)")


def _heading_err_and_drift(s, r):  # noqa: ANN001, ANN202 - as tests/imu/test_pdr_replica.py
    step_rows = r.track.extra["is_step"] == 1
    t = r.track.t_s[step_rows]
    true_h = centred_mean(s.truth.t_s, np.unwrap(s.truth.heading_rad), t, HEADING_WINDOW_S)
    err = np.unwrap(r.track.heading_rad[step_rows]) - true_h
    err = np.unwrap(err - err[0])
    drift = np.interp(t, s.truth.t_s, s.truth.extra["heading_drift_rad"])
    return t, err, drift - drift[0]


def _slope(t, y) -> float:  # noqa: ANN001
    return float(np.polyfit((t - t[0]) / 60.0, np.degrees(y), 1)[0])


def replica(seeds: list[int], cache: Path, scenario: Path | None = None,
            sources: tuple[str, ...] = SOURCES) -> None:
    from pocketnav.session import read_session
    from pocketnav.sim import REPLICA, load_scenario, simulate

    sc = REPLICA if scenario is None else scenario
    for seed in seeds:
        d = cache / f"{sc.stem}_{seed}"
        if not (d / "path3").is_dir():
            simulate(load_scenario(sc), d, seed=seed)
        sessions = {w: read_session(d / w) for w in WALKS}
        model = fit_step_model([sessions["calibration"]])
        for src in sources:
            cfg = ImuConfig(heading_source=src)
            rms, se, sd, es, ds = [], [], [], [], []
            for w in WALKS:
                s = sessions[w]
                t, err, drift = _heading_err_and_drift(s, run_imu(s.imu, start_pose_of(s), model, cfg))
                rms.append(float(np.degrees(np.sqrt(np.mean((err - drift) ** 2)))))
                se.append(_slope(t, err))
                sd.append(_slope(t, drift))
                es.append(err[::10])
                ds.append(drift[::10])
            gap = float(np.sum(np.abs(np.subtract(se, sd))) / np.sum(np.abs(sd)))
            e, dd = np.concatenate(es), np.concatenate(ds)
            beta = float(dd @ e / (dd @ dd))
            print(f"{sc.stem} seed {seed} {src:6s}: RMS(heading error - true drift) "
                  + " / ".join(f"{v:.1f}" for v in rms) + " deg (cal/p1/p2/p3); slopes err "
                  + " / ".join(f"{v:+.2f}" for v in se) + " vs true "
                  + " / ".join(f"{v:+.2f}" for v in sd)
                  + f" deg/min; slope gap ratio {gap:.2f} (< 0.5); gain {beta:.2f} (1 +- 0.5)")


def _gap_errors(t, gyr, bias, roll, pitch, i_max, rng) -> dict[str, list[float]]:  # noqa: ANN001
    from pocketnav.imu.stride_heading import stride_rotation_kernel

    rules = {"hold 0.05 s (UKF)": 0.05, "hold whole gap": 10.0}
    out: dict[str, list[float]] = {k: [] for k in rules}
    n_gap = 25
    cand = [k for k in range(2, len(i_max) - 1) if t[i_max[k + 1]] - t[i_max[k]] < 2.0
            and not np.any(np.diff(t[i_max[k - 2]:i_max[k + 1] + 1]) > 0.05)]
    for k in rng.choice(cand, min(150, len(cand)), replace=False):
        i0, i1 = int(i_max[k]), int(i_max[k + 1])
        g = np.array([-np.sin(pitch[i0]), np.sin(roll[i0]) * np.cos(pitch[i0]),
                      np.cos(roll[i0]) * np.cos(pitch[i0])])
        ref = np.array(stride_rotation_kernel(t, gyr, bias, i0, i1, 0.05, 0.5)[:3]) @ g
        j = int(rng.integers(i0 + 2, i1 - n_gap - 2))
        keep = np.r_[0:j, j + n_gap:len(t)]
        t2, g2, b2 = t[keep], np.ascontiguousarray(gyr[keep]), np.ascontiguousarray(bias[keep])
        res = {name: stride_rotation_kernel(t2, g2, b2, i0, i1 - n_gap, gt, 0.5)
               for name, gt in rules.items()}
        if all(r[3] for r in res.values()):
            for name, r in res.items():
                out[name].append(float(np.degrees(np.array(r[:3]) @ g - ref)))
    return out


def gaps(cache: Path) -> None:
    from pocketnav.imu.pdr import MAT_UT
    from pocketnav.session import read_session
    from pocketnav.sim import REPLICA, load_scenario, simulate

    sys.path.insert(0, str(REPO / "tests" / "imu"))
    from test_attitude import synth_walk  # type: ignore[import-not-found]

    imu, _ = synth_walk(180.0, 7, bias_radps=(0.0, 0.0, 0.0))
    att = estimate_attitude(imu)
    cyc, _ = detect_steps(att.t_s, att.pitch_rad, np.zeros(len(imu), bool), ImuConfig())
    cases = {"synthetic": (imu.t_s, np.ascontiguousarray(imu.gyr_b_radps), att.bias_radps,
                           att.roll_rad, att.pitch_rad, cyc.i_max)}
    d = cache / "paper-replica_20161116"
    if not (d / "path2").is_dir():
        simulate(load_scenario(REPLICA), d, seed=20161116)
    s = read_session(d / "path2")
    r = run_imu(s.imu, start_pose_of(s))
    a = r.attitude.filter_output
    gyr = np.ascontiguousarray(s.imu.gyr_b_radps @ (MAT_UT @ r.placement.mat_tb).T)
    cases["replica path2"] = (s.imu.t_s, gyr, a.bias_radps, a.roll_rad, a.pitch_rad, r.cycles.i_max)
    for name, args in cases.items():
        errs = _gap_errors(*args, np.random.default_rng(20161116))
        print(f"{name}: a 0.25 s gap inside {len(next(iter(errs.values())))} strides, error of the "
              "stride's heading change (deg), RMS / max: "
              + "; ".join(f"{k} {np.sqrt(np.mean(np.square(v))):.2f} / {np.max(np.abs(v)):.1f}"
                          for k, v in errs.items()))


_FIRST_CALL = """
import time, numpy as np
t0 = time.process_time()
from pocketnav.imu.stride_heading import stride_heading
n = 1000
t = np.arange(n) * 0.01
z3, z1 = np.zeros((n, 3)), np.zeros(n)
t1 = time.process_time()
stride_heading(t, z3, z3, z1, z1, np.arange(0, n, 110))
print(time.process_time() - t1)
"""
_TRIVIAL = """
import time, numpy as np
from numba import njit
t0 = time.process_time()
@njit
def f(x):
    s = 0.0
    for i in range(x.size):
        s += x[i] * x[i]
    return s
f(np.zeros(3))
print(time.process_time() - t0)
"""


def cost() -> None:
    import os
    import subprocess

    def run(code: str, cache_dir: str) -> float:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
        out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True,
                             text=True)
        return float(out.stdout.strip().splitlines()[-1])

    with tempfile.TemporaryDirectory() as tmp:
        compiled = run(_FIRST_CALL, tmp)
        loaded = run(_FIRST_CALL, tmp)
        trivial = run(_TRIVIAL, tmp)
    print(f"stride heading, first call in a fresh process: compiled {compiled:.2f} s CPU, from the "
          f"cache {loaded:.2f} s CPU; a trivial @njit function compiled {trivial:.2f} s CPU")


def real(data: Path, sources: tuple[str, ...] = SOURCES) -> None:
    from pocketnav.datasets import sp_sw_har

    rows: dict[str, dict[str, list[float]]] = {s: {} for s in sources}
    fails: dict[str, list[str]] = {s: [] for s in sources}
    for info in sp_sw_har.discover(data / "sp_sw_har"):
        ex = sp_sw_har.load(info)
        for src in sources:
            try:
                u = sp_sw_har.check_execution(ex, ImuConfig(heading_source=src))
            except Exception as exc:  # noqa: BLE001 - an execution the block refuses is reported
                fails[src].append(f"{info.execution_id}: {exc}")
                continue
            rows[src].setdefault(info.placement, []).extend(u["turn_heading_change_deg"])
            if not u["turns_ok"]:
                fails[src].append(info.execution_id)
    for src in sources:
        parts = []
        for pl, d in rows[src].items():
            a = np.abs(np.asarray(d))
            ok = np.abs(a - 180.0) <= 45.0
            parts.append(f"{pl} {int(ok.sum())}/{a.size} ok, |turn| median {np.nanmedian(a):.0f}, "
                         f"median |err| {np.nanmedian(np.abs(a - 180.0)):.1f}")
        print(f"sp_sw_har {src:6s}: " + "; ".join(parts) + f"; executions failing a turn: {len(fails[src])}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", nargs="*", default=["synth", "replica", "real"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[20161116, 20161117, 20161118, 20161119])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    ap.add_argument("--cache", type=Path, default=None, help="folder for the simulated replicas")
    ap.add_argument("--sources", nargs="+", default=list(SOURCES), choices=SOURCES)
    ap.add_argument("--scenario", type=Path, default=None,
                    help="another scenario file (default: the packaged paper replica)")
    a = ap.parse_args()
    if "synth" in a.what:
        synth()
    if "replica" in a.what:
        if a.cache is None:
            with tempfile.TemporaryDirectory() as tmp:
                replica(a.seeds, Path(tmp), a.scenario, tuple(a.sources))
        else:
            replica(a.seeds, a.cache, a.scenario, tuple(a.sources))
    if "gaps" in a.what:
        if a.cache is None:
            with tempfile.TemporaryDirectory() as tmp:
                gaps(Path(tmp))
        else:
            gaps(a.cache)
    if "cost" in a.what:
        cost()
    if "real" in a.what:
        real(a.data, tuple(a.sources))


if __name__ == "__main__":
    main()
