"""The first-run benchmark's command on two source trees, alternated: for each pair, a cold run
(an empty numba cache, compiling ahead as the program does) and three warm runs of ``pocketnav
track`` with one tree's ``src`` first on ``PYTHONPATH``, then the same with the other tree. Each
run's wall, CPU (the command's process and its compile-ahead helper to their exits, as the parent
counts them) and peak resident memory, and the SHA-256 of each track it wrote (the same inputs
must give the same bytes, cold or warm, on either tree).

    OMP_NUM_THREADS=1 python benchmarks/first_run_pairs.py --base /tmp/base/src [--pairs 3]

On a shared machine compare CPU within one run; the wall times count the other processes too.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import os
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent


def _bench():  # noqa: ANN202 - the sibling module bench_first_run
    spec = importlib.util.spec_from_file_location("bench_first_run", HERE / "bench_first_run.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True, help="the other tree's src folder")
    ap.add_argument("--ours", type=Path, default=HERE.parent / "src")
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--warm", type=int, default=3)
    ap.add_argument("--method", default="ekf-smart")
    ap.add_argument("--warm-only", action="store_true",
                    help="fill each tree's cache once, then alternate warm runs only (each pair: "
                         "--warm runs per tree); the cold columns are then the filling runs")
    args = ap.parse_args()
    bench = _bench()
    from pocketnav.calibration import calibrate
    from pocketnav.model import save_model
    from pocketnav.session import read_session
    from pocketnav.sim import REPLICA, load_scenario, simulate

    trees = {"base": args.base.resolve(), "ours": args.ours.resolve()}
    rows: dict[str, list[dict[str, Any]]] = {k: [] for k in trees}
    with tempfile.TemporaryDirectory() as d:
        root = Path(d)
        folders = simulate(load_scenario(REPLICA), root / "sim")
        model = root / "model.json"
        save_model(calibrate([read_session(folders["calibration"])]), model)
        filled: dict[str, tuple[float, float, float, str]] = {}
        for i in range(args.pairs):
            for name, src in trees.items():
                cache = root / (f"cache-{name}" if args.warm_only else f"cache-{name}-{i}")
                cache.mkdir(exist_ok=True)
                out = root / f"track-{name}-{i}.csv"
                cmd = ["track", str(folders["path1"]), "--model", str(model), "--method",
                       args.method, "--out", str(out), "--force"]
                os.environ["PYTHONPATH"] = str(src)

                def once() -> tuple[float, float, float, str]:
                    wall, mb, _, _, cpu = bench._run(cmd, cache)  # noqa: B023 - called here
                    return wall, cpu, mb, hashlib.sha256(out.read_bytes()).hexdigest()  # noqa: B023

                if args.warm_only and name not in filled:
                    filled[name] = once()
                runs = [filled[name] if args.warm_only else once()]
                runs += [once() for _ in range(args.warm)]
                warm = runs[1:]
                row: dict[str, Any] = {"pair": i + 1, "cold_s": runs[0][0], "cold_cpu_s": runs[0][1],
                       "cold_mb": runs[0][2], "warm_s": min(w[0] for w in warm),
                       "warm_cpu_s": min(w[1] for w in warm), "warm_mb": max(w[2] for w in warm),
                       "sha": {r[3][:12] for r in runs}, "load": os.getloadavg()[0]}
                rows[name].append(row)
                print(f"pair {i + 1} {name}: cold {row['cold_s']:.2f} s wall "
                      f"{row['cold_cpu_s']:.2f} s CPU {row['cold_mb']:.0f} MB; warm (best of "
                      f"{args.warm}) {row['warm_s']:.2f} s wall {row['warm_cpu_s']:.2f} s CPU "
                      f"{row['warm_mb']:.0f} MB; track sha256 {sorted(row['sha'])}; "
                      f"load {row['load']:.1f}", flush=True)
    print("\nmedian of the pairs:")
    for name in trees:
        med = {k: statistics.median(float(r[k]) for r in rows[name])
               for k in ("cold_s", "cold_cpu_s", "cold_mb", "warm_s", "warm_cpu_s", "warm_mb")}
        print(f"{name}: " + ", ".join(f"{k} {v:.2f}" for k, v in med.items()))
    shas = {s for name in trees for r in rows[name] for s in r["sha"]}
    print(f"distinct track hashes over every run: {len(shas)}")
    return 0 if len(shas) == 1 else 1


if __name__ == "__main__":
    sys.exit(main())
