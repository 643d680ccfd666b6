"""Compile time per module of a cold ``pocketnav track`` (the first-run benchmark's command): the
CPU time numba spends compiling each kernel, exclusive of the kernels it compiles inside it,
summed by the kernel's module, in the command's own process (with compiling ahead on, the
helper's share is not in it: run with ``POCKETNAV_COMPILE_AHEAD=0`` for the whole work).

    OMP_NUM_THREADS=1 python benchmarks/compile_times.py [--method ekf-smart]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = """
import sys, time
from collections import defaultdict
from numba.core import event

stack, excl = [], defaultdict(float)

class Timer(event.Listener):
    def on_start(self, ev):
        stack.append([ev.data["dispatcher"], time.process_time(), 0.0])
    def on_end(self, ev):
        disp, t0, inner = stack.pop()
        dt = time.process_time() - t0
        excl[disp.py_func.__module__] += dt - inner
        if stack:
            stack[-1][2] += dt

event.register("numba:compile", Timer())
from pocketnav.cli import main
rc = main(sys.argv[1:])
print(f"{sum(excl.values()):7.2f}  all ({time.process_time():.2f} s CPU in the process)")
for mod, s in sorted(excl.items(), key=lambda kv: -kv[1]):
    print(f"{s:7.2f}  {mod}")
sys.exit(rc)
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="ekf-smart")
    args = ap.parse_args()
    from pocketnav.calibration import calibrate
    from pocketnav.model import save_model
    from pocketnav.session import read_session
    from pocketnav.sim import REPLICA, load_scenario, simulate

    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        folders = simulate(load_scenario(REPLICA), root / "sim")
        model = root / "model.json"
        save_model(calibrate([read_session(folders["calibration"])]), model)
        cache = root / "numba-cache"
        cache.mkdir()
        r = subprocess.run([sys.executable, "-c", CHILD, "track", str(folders["path1"]), "--model",
                            str(model), "--method", args.method, "--out", str(root / "track.csv")],
                           env={**os.environ, "NUMBA_CACHE_DIR": str(cache)}, timeout=900,
                           capture_output=True, text=True)
        if r.returncode != 0:
            print(r.stderr[-2000:], file=sys.stderr)
            return r.returncode
        print("compile CPU s, by module (exclusive):")
        print(r.stdout.split("\n", 1)[1] if r.stdout.startswith("/") else r.stdout, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
