"""Where a warm ``pocketnav track`` (the first-run benchmark's command, numba's cache filled)
spends its time: wall and CPU of each part, the imports inside each part, and every kernel numba
loads from its cache.

    OMP_NUM_THREADS=1 python benchmarks/first_run_parts.py [--method ekf-smart] [--repeat 3]

It fills a numba cache with one cold run, then runs the command ``--repeat`` times more in fresh
processes, each timing its parts by wrapping the functions named below (the wrapper's own cost is
a few microseconds per call) and the imports by wrapping the import system's ``_find_and_load``
(outermost imports only, so nested ones are not counted twice). Parts (nested parts are inside
their parent's time):

- ``startup``: the interpreter up to this program's first line (measured by the parent);
- ``import cli``: ``import pocketnav.cli`` (typer and the package's base);
- ``cli setup``: ``main()`` up to the ``track`` command's body (typer building the commands);
- ``track``: the command's body, and inside it the session read, the model read, the IMU block
  (the placement search, the lever arm, the attitude UKF), the WLS fixes, the filter, the writes;
- ``exit``: from ``main()``'s return to the process's end (measured by the parent).

The per-kernel table: each ``Cache.load_overload`` call (numba's on-disk cache, one per kernel and
signature), the first with numba's one-off registry set-up (``target_context.refresh``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = r"""
import json, sys, time
t_first = time.time()
w0, c0 = time.perf_counter(), time.process_time()
import _frozen_importlib as _fi

parts = {}       # name -> [wall, cpu, import wall, calls]
stack = []       # open parts: [name, wall0, cpu0, import wall at start]
imp = [0.0, 0]   # outermost import wall so far, depth
_orig = _fi._find_and_load

def _find_and_load(name, import_):
    imp[1] += 1
    t = time.perf_counter()
    try:
        return _orig(name, import_)
    finally:
        imp[1] -= 1
        if imp[1] == 0:
            imp[0] += time.perf_counter() - t

_fi._find_and_load = _find_and_load

def begin(name):
    stack.append([name, time.perf_counter(), time.process_time(), imp[0]])

def end():
    name, w, c, i = stack.pop()
    p = parts.setdefault(name, [0.0, 0.0, 0.0, 0])
    p[0] += time.perf_counter() - w
    p[1] += time.process_time() - c
    p[2] += imp[0] - i
    p[3] += 1

def wrap(mod, attr, name):
    fn = getattr(mod, attr)
    def w(*a, **k):
        begin(name)
        try:
            return fn(*a, **k)
        finally:
            end()
    setattr(mod, attr, w)

begin("import cli")
import pocketnav.cli as cli
end()

loads = []
def hook_numba():
    from numba.core import caching
    orig = caching.Cache.load_overload
    def load_overload(self, sig, target_context):
        w, c = time.perf_counter(), time.process_time()
        try:
            return orig(self, sig, target_context)
        finally:
            loads.append([self._py_func.__module__ + "." + self._py_func.__qualname__, str(sig),
                          time.perf_counter() - w, time.process_time() - c])
    caching.Cache.load_overload = load_overload

def hook_track():
    # imported here, inside the "track" part, as the command would: the first import of each
    # module is charged to the part that asks for it
    import pocketnav.pipeline as P
    import pocketnav.fusion.methods as M
    import pocketnav.imu.pdr as PDR
    import pocketnav.imu.handover as HO
    import pocketnav.imu.lever_arm as LA
    import pocketnav.imu.attitude as ATT
    hook_numba()
    wrap(P, "load_session_with", "session read")
    wrap(P, "load_model", "model read")
    wrap(P, "resolve_fusion", "fusion config")
    wrap(P, "write_track_csv", "write csv")
    wrap(P, "run_methods", "run_methods")
    wrap(M, "prepare_inputs", "prepare_inputs")
    wrap(M, "run_imu", "IMU block")
    wrap(PDR, "placement_groups", "placement search")
    wrap(PDR, "remove_lever_arm", "lever arm")
    wrap(ATT, "estimate_attitude", "attitude UKF")
    wrap(PDR, "estimate_placement", "placement (per part)")
    wrap(PDR, "detect_steps", "steps")
    wrap(M, "ranged_observations", "ranging (GMM)")
    wrap(M, "wls_fixes", "WLS fixes")
    wrap(M, "epoch_ranges", "epoch ranges")
    wrap(M, "filter_track", "filter")

_track = cli.track
def track(*a, **k):
    end()  # cli setup
    begin("track")
    try:
        begin("track imports + hooks")
        hook_track()
        end()
        return _track(*a, **k)
    finally:
        end()

# typer reads the command's signature: keep it on the wrapper
import functools
functools.update_wrapper(track, _track)
for info in cli.app.registered_commands:
    if info.callback is _track:
        info.callback = track
begin("cli setup")
rc = cli.main()  # as the installed program calls it: sys.argv[1:], the collector frozen at the end
w1, c1 = time.perf_counter(), time.process_time()
print("PARTS", json.dumps({"t_first": t_first, "main_wall": w1 - w0, "main_cpu": c1 - c0,
                            "imports": imp[0], "parts": parts, "loads": loads}), file=sys.stderr)
sys.exit(rc)
"""


def run_once(args: list[str], env: dict[str, str]) -> dict:
    t0 = time.time()
    w0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", CHILD, *args], env=env, capture_output=True,
                       text=True, timeout=900)
    wall = time.perf_counter() - w0
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-3000:])
    line = next(ln for ln in r.stderr.splitlines() if ln.startswith("PARTS "))
    d = json.loads(line[6:])
    d["wall"] = wall
    d["startup"] = d["t_first"] - t0
    d["exit"] = wall - d["startup"] - d["main_wall"]
    return d


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="ekf-smart")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--data", type=Path, default=None,
                    help="a folder with sim/path1 and model.json from an earlier run (kept)")
    args = ap.parse_args()
    from pocketnav.calibration import calibrate
    from pocketnav.model import save_model
    from pocketnav.session import read_session
    from pocketnav.sim import REPLICA, load_scenario, simulate

    with tempfile.TemporaryDirectory() as d:
        root = args.data or Path(d)
        if not (root / "model.json").exists():
            folders = simulate(load_scenario(REPLICA), root / "sim")
            save_model(calibrate([read_session(folders["calibration"])]), root / "model.json")
        cache = Path(d) / "numba-cache"
        cache.mkdir()
        env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
        cmd = ["track", str(root / "sim" / "path1"), "--model", str(root / "model.json"),
               "--method", args.method, "--out", str(Path(d) / "track.csv")]
        run_once(cmd, env)  # fills the cache
        runs = [run_once(cmd, env) for _ in range(args.repeat)]
    best = min(runs, key=lambda r: r["wall"])
    walls = ", ".join(f"{r['wall']:.2f}" for r in runs)
    print(f"warm runs, wall s: {walls}; the best one "
          f"(load {os.getloadavg()[0]:.2f}):")
    print(f"{'part':28s} {'wall s':>7s} {'CPU s':>7s} {'imports s':>9s} calls")
    print(f"{'startup (interpreter)':28s} {best['startup']:7.3f}")
    for name, (w, c, i, n) in best["parts"].items():
        print(f"{name:28s} {w:7.3f} {c:7.3f} {i:9.3f} {n:5d}")
    print(f"{'exit':28s} {best['exit']:7.3f}")
    print(f"{'all (wall / CPU in main)':28s} {best['wall']:7.3f} {best['main_cpu']:7.3f} "
          f"{best['imports']:9.3f}")
    print(f"\nkernels loaded from numba's cache: {len(best['loads'])} "
          f"({len({ld[0] for ld in best['loads']})} distinct functions)")
    for fn, sig, w, c in best["loads"]:
        print(f"{w * 1e3:8.1f} ms wall {c * 1e3:8.1f} ms CPU  {fn}{sig}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
