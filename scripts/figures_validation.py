"""Run `pocketnav validate` on the shared data and refresh docs/figures/validation_*.png.

Usage (from the repository root)::

    .venv/bin/python scripts/figures_validation.py [--data ../shared/data] [--out validation-report]

Prints the per-dataset summary table used in docs/validation.md (Markdown) and the timing.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from pocketnav.validate import format_summary, run_validation

REPO = Path(__file__).resolve().parents[1]


def summary_table(doc: dict) -> str:
    rows = ["| dataset | status | units | time (s) | headline |", "|---|---|---|---|---|"]
    for name, e in doc["datasets"].items():
        s = e.get("summary") or {}
        head = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                         for k, v in s.items() if isinstance(v, (int, float, bool)))
        rows.append(f"| {name} | {e['status']} | {len(e.get('units') or {})} | "
                    f"{e.get('elapsed_s') or 0:.1f} | {head or (e.get('error') or '')} |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=str(REPO / ".." / "shared" / "data"))
    ap.add_argument("--out", default=str(REPO / "validation-report"))
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    doc = run_validation(a.data, a.out, jobs=a.jobs, force=False)
    print(format_summary(doc))
    print(summary_table(doc))
    dst = REPO / "docs" / "figures"
    dst.mkdir(parents=True, exist_ok=True)
    for p in sorted((Path(a.out) / "figures").glob("validation_*.png")):
        shutil.copy(p, dst / p.name)
        print(f"copied {p.name}")


if __name__ == "__main__":
    main()
