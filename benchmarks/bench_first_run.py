"""First-run time: ``pocketnav track`` of one replica path with an empty numba cache (what a new user
meets first: every kernel it uses compiles) against the same command with that cache warm, each in
a fresh process, with the resident memory of each. The target (issue 11): cold <= 10 s, warm <=
1.5 s; the ratio cold / warm is what to compare between runs (timings are noisy). Each run's CPU
time (user + system, of the child process) is reported beside its wall time: on a shared machine
the wall time counts the other processes' share of the cores too.

A cold run with two or more cores compiles the WLS and filter kernels in a second process while
the first runs the IMU block (:mod:`pocketnav.fusion.ahead`): ``cpu_cold_s`` is the command's
own process, ``cpu_cold_ahead_s`` that helper's (both up to the command's end). The ``*_total_s``
figures are all the CPU of the run as the parent counts it: the command's process and its helper
to their exits (the interpreter's exit included). ``cold_serial_s`` is the same cold run with
compiling ahead turned off (``POCKETNAV_COMPILE_AHEAD=0``, one process), in the same run."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pocketnav.calibration import calibrate
from pocketnav.model import save_model
from pocketnav.session import read_session
from pocketnav.sim import REPLICA, load_scenario, simulate

CHILD = """
import resource, sys
from pocketnav.cli import main
rc = main()  # as the installed program calls it (its arguments: sys.argv[1:])
ru = resource.getrusage(resource.RUSAGE_SELF)
rc_ = resource.getrusage(resource.RUSAGE_CHILDREN)
# the peak of this program's own memory: ru_maxrss keeps the forked parent's (the simulation's)
hwm = ru.ru_maxrss
try:
    with open("/proc/self/status") as fh:
        hwm = next(int(ln.split()[1]) for ln in fh if ln.startswith("VmHWM:"))
except (OSError, StopIteration):
    pass
print("MAXRSS_KB", hwm, file=sys.stderr)
print("CPU_S", ru.ru_utime + ru.ru_stime, file=sys.stderr)
print("CPU_CHILDREN_S", rc_.ru_utime + rc_.ru_stime, file=sys.stderr)
sys.exit(rc)
"""


def _run(args: list[str], cache: Path, **env_extra: str
         ) -> tuple[float, float, float, float, float]:
    """Wall time (s), peak resident memory (MB), CPU time (s) of ``pocketnav ARGS`` in a fresh
    process up to its command's end, CPU time (s) of the processes it started (the compile-ahead
    helper) and the CPU time (s) of all of them to the end (the interpreter's exit included)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), **env_extra}
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", CHILD, *args], env=env, capture_output=True,
                       text=True, timeout=600)
    dt = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_all = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    if r.returncode != 0:
        raise RuntimeError(f"pocketnav {' '.join(args)} failed: {r.stderr[-2000:]}")
    kb = next(int(ln.split()[1]) for ln in r.stderr.splitlines() if ln.startswith("MAXRSS_KB"))
    cpu = next(float(ln.split()[1]) for ln in r.stderr.splitlines() if ln.startswith("CPU_S "))
    cpu_c = next(float(ln.split()[1]) for ln in r.stderr.splitlines()
                 if ln.startswith("CPU_CHILDREN_S"))
    return dt, kb / 1024.0, cpu, cpu_c, cpu_all


def bench_first_run_track() -> dict:
    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        folders = simulate(load_scenario(REPLICA), root / "sim")
        model = root / "model.json"
        save_model(calibrate([read_session(folders["calibration"])]), model)
        args = ["track", str(folders["path1"]), "--model", str(model), "--method", "ekf-smart",
                "--out", str(root / "track.csv")]
        serial = root / "numba-cache-serial"
        serial.mkdir()
        serial_s, _, serial_cpu, _, serial_all = _run(args, serial, POCKETNAV_COMPILE_AHEAD="0")
        cache = root / "numba-cache"
        cache.mkdir()
        cold_s, cold_mb, cold_cpu, cold_ahead_cpu, cold_all = _run(args, cache)
        warm = [_run(args, cache) for _ in range(3)]
        warm_s = min(w[0] for w in warm)
        warm_mb = max(w[1] for w in warm)
    return {"name": "cli.track_first_run_cold_vs_warm", "ours_s": cold_s,
            "baseline": "the same command with a warm numba cache (best of 3)",
            "baseline_s": warm_s, "target": "cold <= 10 s and warm <= 1.5 s",
            "met": cold_s <= 10.0 and warm_s <= 1.5, "cold_over_warm": cold_s / warm_s,
            "rss_cold_mb": round(cold_mb, 1), "rss_warm_mb": round(warm_mb, 1),
            "cpu_cold_s": round(cold_cpu, 2), "cpu_cold_ahead_s": round(cold_ahead_cpu, 2),
            "cpu_cold_total_s": round(cold_all, 2),
            "cold_serial_s": round(serial_s, 2), "cpu_cold_serial_s": round(serial_cpu, 2),
            "cpu_cold_serial_total_s": round(serial_all, 2),
            "cpu_warm_s": round(min(w[2] for w in warm), 2),
            "cpu_warm_total_s": round(min(w[4] for w in warm), 2),
            "load_avg_1min": round(os.getloadavg()[0], 2)}


BENCHMARKS = [bench_first_run_track]

if __name__ == "__main__":
    print(json.dumps(bench_first_run_track(), indent=1))
