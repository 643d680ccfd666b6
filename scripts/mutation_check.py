"""A small mutation check (issue 20): do the tests notice when the code is wrong?

Each mutant changes ONE operator or constant of a target module (``+`` <-> ``-``, ``*`` <-> ``/``,
``<`` <-> ``<=``, ``>`` <-> ``>=``, ``==`` <-> ``!=``, ``and`` <-> ``or``, a numeric constant x2, or
0 -> 1), is written into a temporary copy of ``src/pocketnav`` and the tests that target the
module are run against it (``PYTHONPATH`` puts the copy first; ``-x``, so a killed mutant stops at
its first failure). A mutant is *killed* when the tests fail, *survives* when they pass; mutants
whose tests time out count as killed (reported apart). Docstrings are never mutated.

Not part of the default test run (it takes minutes; a mutant of a numba kernel module recompiles
every kernel of that module, about a minute). ``--sample N --seed S`` runs a deterministic sample
of N mutants per target (the same N and S give the same mutants on the same source); the numba
cache of the checkout is copied into the temporary tree (with its time stamps), so only the
mutated module's kernels recompile. Usage::

    .venv/bin/python scripts/mutation_check.py                 # every target, every mutant
    .venv/bin/python scripts/mutation_check.py metrics --limit 10
    .venv/bin/python scripts/mutation_check.py fusion/ekf --sample 25 --seed 20 --json out.json

Prints the kill rate per target and lists the survivors (line, original -> mutant).
"""

from __future__ import annotations

import argparse
import ast
import copy
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable

_EKF, _HB_SM, _TC = ("tests/fusion/test_ekf.py", "tests/fusion/test_smoother.py",
                     "tests/fusion/test_ekf_tc.py")
TARGETS: dict[str, tuple[str, list[str]]] = {
    "fusion/ekf": ("pocketnav/fusion/ekf.py", [_EKF, _HB_SM]),
    "fusion/ekf_hb": ("pocketnav/fusion/ekf_hb.py", [_EKF, _HB_SM, _TC]),
    "fusion/ekf_tc": ("pocketnav/fusion/ekf_tc.py", [_TC, _HB_SM]),
    "fusion/smoother": ("pocketnav/fusion/smoother.py", [_HB_SM, _TC]),
    "fusion/_kernels": ("pocketnav/fusion/_kernels.py", [_EKF, _HB_SM, _TC]),
    "fusion/methods": ("pocketnav/fusion/methods.py",
                       ["tests/fusion/test_methods.py", "tests/fusion/test_method_table.py", _TC]),
    "fusion/venue_ekf": ("pocketnav/fusion/venue_ekf.py", ["tests/fusion/test_venue_ekf.py"]),
    "metrics": ("pocketnav/metrics.py",
                ["tests/test_metrics.py", "tests/datasets/test_ranging.py",
                 "tests/report/test_figures.py", "tests/test_competition_score.py"]),
    "imu/steps": ("pocketnav/imu/steps.py",
                  ["tests/imu/test_steps.py", "tests/imu/test_step_model.py"]),
}

SWAP_BIN = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult,
            ast.FloorDiv: ast.Mult, ast.Pow: ast.Mult}
SWAP_CMP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt, ast.Eq: ast.NotEq,
            ast.NotEq: ast.Eq}
SWAP_BOOL = {ast.And: ast.Or, ast.Or: ast.And}


@dataclass
class Mutant:
    index: int
    line: int
    kind: str
    before: str
    after: str
    status: str = ""
    seconds: float = 0.0


def _docstring_nodes(tree: ast.AST) -> set[int]:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            body = getattr(node, "body", [])
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                out.add(id(body[0].value))
    return out


def _sites(tree: ast.AST) -> list[tuple[ast.AST, str]]:
    """Every mutable node in a fixed (walk) order, with its kind."""
    skip = _docstring_nodes(tree)
    sites: list[tuple[ast.AST, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp) and type(node.op) in SWAP_BIN:
            sites.append((node, "binop"))
        elif isinstance(node, ast.AugAssign) and type(node.op) in SWAP_BIN:
            sites.append((node, "augassign"))
        elif isinstance(node, ast.Compare) and type(node.ops[0]) in SWAP_CMP:
            sites.append((node, "compare"))
        elif isinstance(node, ast.BoolOp):
            sites.append((node, "boolop"))
        elif isinstance(node, ast.Constant) and id(node) not in skip \
                and type(node.value) in (int, float) and not isinstance(node.value, bool):
            sites.append((node, "constant"))
    return sites


def _mutate(node: ast.AST, kind: str) -> None:
    if kind in ("binop", "augassign"):
        node.op = SWAP_BIN[type(node.op)]()  # type: ignore[attr-defined]
    elif kind == "compare":
        node.ops[0] = SWAP_CMP[type(node.ops[0])]()  # type: ignore[attr-defined]
    elif kind == "boolop":
        node.op = SWAP_BOOL[type(node.op)]()  # type: ignore[attr-defined]
    else:
        v = node.value  # type: ignore[attr-defined]
        node.value = 1 if v == 0 else v * 2  # type: ignore[attr-defined]


def mutants(source: str) -> list[tuple[Mutant, str]]:
    """Every single-site mutant of ``source``: (description, mutated module source)."""
    tree = ast.parse(source)
    out = []
    for i, (_, kind) in enumerate(_sites(tree)):
        t2 = copy.deepcopy(tree)
        node, _ = _sites(t2)[i]
        before = ast.unparse(node)
        _mutate(node, kind)
        after = ast.unparse(node)
        out.append((Mutant(i, node.lineno, kind, before[:70], after[:70]), ast.unparse(t2)))
    return out


def select(all_mutants: list, limit: int | None, sample: int | None, seed: int,
           only: list[int] | None = None) -> list:
    """The first ``limit`` mutants, a seeded sample of ``sample`` of them in source order, or the
    mutants numbered ``only`` (a survivor's ``index`` in the JSON, to re-check it)."""
    if only:
        return [m for m in all_mutants if m[0].index in set(only)]
    if sample is not None and sample < len(all_mutants):
        keep = sorted(random.Random(seed).sample(range(len(all_mutants)), sample))
        return [all_mutants[i] for i in keep]
    return all_mutants[:limit]


def _copy_tree(dst: Path) -> None:
    """``src/pocketnav`` without byte code but with numba's cache files (time stamps kept, which
    numba's index checks against the source's), so unmutated kernels need no recompiling."""
    def ignore(folder: str, names: list[str]) -> list[str]:
        if Path(folder).name == "__pycache__":
            return [n for n in names if not n.endswith((".nbi", ".nbc"))]
        return []
    shutil.copytree(REPO / "src" / "pocketnav", dst, ignore=ignore)


def run_target(name: str, limit: int | None, timeout_s: float, sample: int | None = None,
               seed: int = 0, only: list[int] | None = None,
               tests_override: list[str] | None = None) -> tuple[list[Mutant], int]:
    rel, tests = TARGETS[name]
    tests = tests_override or tests
    src = (REPO / "src" / rel).read_text(encoding="utf-8")
    every = mutants(src)
    todo = select(every, limit, sample, seed, only)
    results = []
    with tempfile.TemporaryDirectory(prefix="pn-mut-") as tmp:
        root = Path(tmp) / "src"
        _copy_tree(root / "pocketnav")
        target = root / rel
        env = {**os.environ, "PYTHONPATH": str(root), "PYTHONDONTWRITEBYTECODE": "1",
               "NUMBA_DISABLE_JIT": os.environ.get("NUMBA_DISABLE_JIT", "0")}
        cmd = [PY, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-p", "no:randomly",
               "--no-header", "-o", "addopts=", *tests]
        # the unmutated copy must pass, or every mutant would look killed
        base = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout_s)
        if base.returncode != 0:
            raise SystemExit(f"{name}: the tests fail on the unmutated copy:\n{base.stdout[-2000:]}")
        for m, code in todo:
            target.write_text(code, encoding="utf-8")
            t0 = time.perf_counter()
            try:
                r = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True,
                                   timeout=timeout_s)
                m.status = "survived" if r.returncode == 0 else "killed"
            except subprocess.TimeoutExpired:
                m.status = "timeout"
            m.seconds = round(time.perf_counter() - t0, 1)
            results.append(m)
            print(f"  {name}:{m.line} {m.kind:9s} {m.before!r} -> {m.after!r}: {m.status}",
                  flush=True)
        target.write_text(src, encoding="utf-8")
    return results, len(every)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("targets", nargs="*", help=f"some of {list(TARGETS)} (default: all)")
    ap.add_argument("--limit", type=int, default=None, help="at most this many mutants per target")
    ap.add_argument("--sample", type=int, default=None,
                    help="a seeded sample of this many mutants per target")
    ap.add_argument("--seed", type=int, default=20, help="the sample's seed")
    ap.add_argument("--index", type=int, nargs="+", default=None,
                    help="only the mutants with these indices (re-check survivors)")
    ap.add_argument("--tests", nargs="+", default=None,
                    help="run these tests instead of the target's (re-check a survivor against "
                         "the test written for it)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds per mutant's test run")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    a = ap.parse_args(argv)
    bad = [t for t in a.targets if t not in TARGETS]
    if bad:
        ap.error(f"unknown target(s) {bad}; choose from {list(TARGETS)}")
    report = {}
    for name in a.targets or list(TARGETS):
        res, n_all = run_target(name, a.limit, a.timeout, a.sample, a.seed, a.index,
                                  a.tests)
        killed = sum(m.status != "survived" for m in res)
        rate = killed / len(res) if res else float("nan")
        report[name] = {"mutants": len(res), "of": n_all, "sample": a.sample, "seed": a.seed,
                        "killed": killed,
                        "timeouts": sum(m.status == "timeout" for m in res),
                        "kill_rate": rate, "survivors": [asdict(m) for m in res if m.status == "survived"]}
        print(f"{name}: {killed}/{len(res)} killed ({100 * rate:.0f} %; {len(res)} of {n_all} "
              f"mutants)")
        for m in res:
            if m.status == "survived":
                print(f"    survived  line {m.line}: {m.before}  ->  {m.after}")
        if a.json:  # after each target, so a long run keeps what it measured
            a.json.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    if a.json:
        a.json.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
