"""Run every benchmark of the project and write ``bench-results.json``.

Each ``benchmarks/bench_*.py`` module exposes ``BENCHMARKS``: a list of functions taking no argument
and returning a dict with

- ``name``: str
- ``ours_s``: float, our time (best of repeats), s
- ``baseline``: str, what we compare against (measured in the same run)
- ``baseline_s``: float, its time, s
- ``target``: str, human-readable target, e.g. ``">= 100x"`` or ``"<= 1 s"``
- ``met``: bool, whether the target is met (the function decides: ratio or absolute time)
- optional extra keys (``peak_mb``, ``agreement``, ...), kept in the output.

``ratio`` = baseline_s / ours_s is computed here. Timings are noisy: compare ratios within one run.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import platform
import sys
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent


def best_of(fn, repeat: int = 3, number: int = 1) -> float:
    """Best wall time of ``repeat`` runs of ``number`` calls, per call, s."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    sys.modules[path.stem] = mod
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench-results.json")
    ap.add_argument("-k", default="", help="only benchmarks whose name contains this")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(HERE))
    results = []
    for path in sorted(HERE.glob("bench_*.py")):
        mod = _load(path)
        for fn in getattr(mod, "BENCHMARKS", []):
            if args.k and args.k not in fn.__name__ and args.k not in path.stem:
                continue
            print(f"running {path.stem}.{fn.__name__} ...", flush=True)
            try:
                r = fn()
            except Exception:
                traceback.print_exc()
                r = {"name": f"{path.stem}.{fn.__name__}", "ours_s": None, "baseline": None,
                     "baseline_s": None, "target": None, "met": False, "error": "crashed"}
            bs, os_ = r.get("baseline_s"), r.get("ours_s")
            r["ratio"] = (bs / os_) if (bs and os_) else None
            results.append(r)
    from pocketnav import __version__

    doc = results
    Path(args.out).write_text(json.dumps(doc, indent=2) + "\n")
    meta = {"version": __version__, "python": platform.python_version(), "machine": platform.machine()}
    print(f"\npocketnav {meta['version']} on Python {meta['python']} ({meta['machine']})")
    hdr = f"{'benchmark':<44} {'ours_s':>10} {'baseline':<30} {'base_s':>10} {'ratio':>8} {'target':>12} met"
    print(hdr)
    print("-" * len(hdr))
    for r in results:
        def f(v, w, p=4):
            return f"{v:>{w}.{p}g}" if isinstance(v, (int, float)) and v is not None else f"{'-':>{w}}"
        print(f"{r['name']:<44} {f(r['ours_s'], 10)} {str(r['baseline'])[:30]:<30} "
              f"{f(r['baseline_s'], 10)} {f(r['ratio'], 8)} {str(r['target']):>12} "
              f"{'yes' if r['met'] else 'NO'}")
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
