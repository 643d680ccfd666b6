"""A warm ``pocketnav track`` as the program runs it (``main()``: the collector frozen before the
exit) against the same call with ``argv`` (the collector left as it was) on this tree, and the
program on another tree, alternated ``--n`` times; also ``import pocketnav.cli,
pocketnav.pipeline`` on both trees. CPU of each child process to its end (the interpreter's exit
included), as the parent counts it; the first run of each tree fills its numba cache and is not
counted.

    OMP_NUM_THREADS=1 python benchmarks/first_run_ab.py --base /tmp/base/src --data DIR [--n 7]

``DIR`` holds ``sim/path1`` and ``model.json`` (``benchmarks/first_run_parts.py --data DIR``
makes them when missing).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True)
    ap.add_argument("--ours", type=Path, default=Path(__file__).resolve().parents[1] / "src")
    ap.add_argument("--data", type=Path, required=True)
    ap.add_argument("--n", type=int, default=7)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        cmd = ["track", str(args.data / "sim" / "path1"), "--model", str(args.data / "model.json"),
               "--method", "ekf-smart", "--out", str(Path(d) / "t.csv"), "--force"]
        prog = f"import sys\nsys.argv = ['pocketnav', *{cmd!r}]\nfrom pocketnav.cli import main\nmain()"
        call = f"from pocketnav.cli import main\nmain({cmd!r})"
        imp = "import pocketnav.cli, pocketnav.pipeline"
        cases = {"ours main()": (args.ours, prog, "ours"), "ours main(argv)": (args.ours, call, "ours"),
                 "base main()": (args.base, prog, "base"), "ours import": (args.ours, imp, ""),
                 "base import": (args.base, imp, "")}
        res: dict[str, list[float]] = {k: [] for k in cases}
        for rep in range(args.n + 1):
            for k, (src, code, cache) in cases.items():
                env = {**os.environ, "PYTHONPATH": str(src), "OMP_NUM_THREADS": "1",
                       "NUMBA_CACHE_DIR": str(Path(d) / f"cache-{cache or 'none'}")}
                r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                   text=True, timeout=900)
                r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                if p.returncode != 0:
                    print(p.stderr[-2000:], file=sys.stderr)
                    return 1
                if rep == 0 and cache:
                    continue  # fills the cache
                res[k].append((r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime))
    for k, v in res.items():
        print(f"{k:16s} CPU s median {statistics.median(v):.2f} min {min(v):.2f} "
              f"max {max(v):.2f} (n={len(v)})")
    print(f"load {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
