"""Where a batch task's CPU goes: the phase counters and thread clocks of ``bench_task_overhead``.

The counters wrap, by name, the functions a logfile's task (:func:`pocketnav.batch.tasks.run_file`)
and :func:`pocketnav.batch.run.run_batch` call, with ``time.thread_time`` around each call (the
CPU of the calling thread only). They are installed in the worker (``client.run``) and in this
process, and they look the functions up where the callers do (the module attribute at call time),
so the same counters work on an older checkout of the package (``PN_BENCH_BATCH_BASE``). The
thread clocks (``pthread_getcpuclockid``) give every Python thread's CPU: the worker's task thread
and event loop, this process's main thread (``run_batch``) and IO loop (the LocalCluster's
scheduler, the client's and the nanny's communication).
"""

from __future__ import annotations

import importlib
import re
import threading
import time
from collections.abc import Callable
from typing import Any

TASK_PHASES = [
    ("pocketnav.batch.tasks", "note_attempt", "attempt line (OUT/.batch/attempts)"),
    ("pocketnav.csvio", "remove_stale_temps", "atomic folder: stale temporaries"),
    ("pocketnav.readers", "load_session", "read the recording"),
    ("pocketnav.model", "load_model", "read the model file"),
    ("pocketnav.fusion.methods", "run_methods", "methods (the pipeline)"),
    ("pocketnav.batch.tasks", "_evaluate", "evaluation"),
    ("pocketnav.pipeline", "write_tracks", "track files"),
    ("pocketnav.batch.tasks", "_finish", "rows.json + manifest (hashes)"),
    ("pocketnav.batch.tasks", "_model_file", "_model_file (all of the above from read)"),
]
"""``(module, function, label)`` of a logfile task's phases, in the order they run."""
METHODS_LABEL = "methods (the pipeline)"

CLIENT_PHASES = [
    ("pocketnav.batch.run", "load_spec", "read the spec"),
    ("pocketnav.batch.run", "_check_out", "check OUT"),
    ("pocketnav.batch.run", "_inputs_sha", "hash the inputs"),
    ("pocketnav.batch.run", "_model_sha", "hash the model file"),
    ("pocketnav.batch.run", "_context", "context + task keys"),
    ("pocketnav.batch.run", "is_complete", "resume check (manifests)"),
    ("pocketnav.batch.run", "kernels_cached", "kernel cache check"),
    ("pocketnav.batch.run", "_collect", "submit + per-result work"),
    ("pocketnav.batch.run", "summarize", "summary statistics"),
    ("pocketnav.batch.run", "format_rows", "table.csv text"),
    ("pocketnav.batch.run", "_report", "report.md text"),
    ("pocketnav.batch.run", "atomic_write_text", "writes (table, summary, batch.json, report)"),
]
"""``(module, function, label)`` of :func:`pocketnav.batch.run.run_batch`'s parts."""

_ACC: dict[str, list[float]] = {}
_LOCK = threading.Lock()


def _wrap(fn: Callable[..., Any], label: str) -> Callable[..., Any]:
    import resource

    def counted(*a: Any, **k: Any) -> Any:
        r0 = resource.getrusage(resource.RUSAGE_THREAD)
        c0 = time.thread_time()
        try:
            return fn(*a, **k)
        finally:
            dt = time.thread_time() - c0
            r1 = resource.getrusage(resource.RUSAGE_THREAD)
            with _LOCK:
                v = _ACC.setdefault(label, [0.0, 0, 0.0, 0.0])
                v[0] += dt
                v[1] += 1
                v[2] += r1.ru_minflt - r0.ru_minflt  # page faults (minor) of the thread
                v[3] += r1.ru_stime - r0.ru_stime  # its system CPU

    counted.__wrapped__ = fn  # type: ignore[attr-defined]
    counted._pn_counted = True  # type: ignore[attr-defined]
    return counted


def install(which: str = "task") -> list[str]:
    """Wrap the phases' functions in this process (idempotent); the labels installed."""
    out = []
    for mod, name, label in TASK_PHASES if which == "task" else CLIENT_PHASES:
        m = importlib.import_module(mod)
        fn = getattr(m, name, None)
        if fn is None:
            continue
        if not getattr(fn, "_pn_counted", False):
            setattr(m, name, _wrap(fn, label))
        out.append(label)
    return out


def take() -> dict[str, list[float]]:
    """The counters since the last call (CPU s, calls, minor page faults, system CPU s) by label,
    and reset them."""
    with _LOCK:
        out = {k: list(v) for k, v in _ACC.items()}
        _ACC.clear()
    return out


def thread_cpu() -> dict[str, float]:
    """CPU seconds of every live Python thread of this process, by kind: ``task thread`` (dask's
    executor), ``main`` (a worker's event loop, or the client's main thread), ``IO loop``, else
    the thread's name without its numbers."""
    out: dict[str, float] = {}
    for t in threading.enumerate():
        if t.ident is None:
            continue
        try:
            c = time.clock_gettime(time.pthread_getcpuclockid(t.ident))
        except (OSError, OverflowError):
            continue
        name = "task thread" if "Dask-Default-Threads" in t.name else \
            "main" if t is threading.main_thread() else re.sub(r"[-_ ]*\d+", "", t.name)
        out[name] = out.get(name, 0.0) + c
    return out


def process_cpu() -> float:
    """This process's CPU (user + system, every thread)."""
    import psutil

    c = psutil.Process().cpu_times()
    return float(c.user + c.system)


def environ(name: str) -> str | None:
    import os

    return os.environ.get(name)


def diff(a: dict[str, float], b: dict[str, float]) -> dict[str, float]:
    return {k: b[k] - a.get(k, 0.0) for k in b if b[k] - a.get(k, 0.0) > 0}


def median(vals: list[float]) -> float:
    s = sorted(vals)
    n = len(s)
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def table(runs: dict[str, dict[str, Any]], n: int) -> str:
    """The per-phase table (ms of CPU per task, median of the runs) of one or more variants
    (``{variant: result of bench_task_overhead's measurement}``)."""
    names = list(runs)
    rows: list[tuple[str, list[str]]] = []

    def add(label: str, get: Callable[[dict[str, Any]], list[float] | None],
            scale: float = 1000.0) -> None:
        cells = []
        for v in names:
            vals = get(runs[v])
            cells.append("-" if not vals else f"{scale * median(vals) / n:.1f}")
        rows.append((label, cells))

    def phase(where: str, label: str, i: int = 0) -> Callable[[dict[str, Any]], list[float] | None]:
        def get(r: dict[str, Any]) -> list[float] | None:
            vals = [(p[where].get(label) or [0.0] * 4)[i] for p in r["runs"]]
            return vals if any(vals) else None
        return get

    def field(*keys: str) -> Callable[[dict[str, Any]], list[float] | None]:
        def get(r: dict[str, Any]) -> list[float] | None:
            vals = []
            for p in r["runs"]:
                x: Any = p
                for k in keys:
                    x = x.get(k, 0.0) if isinstance(x, dict) else 0.0
                vals.append(float(x))
            return vals if any(vals) else None
        return get

    rows.append(("**worker, the task's thread**", [""] * len(names)))
    for _, _, label in TASK_PHASES:
        add(f"  {label}", phase("worker_phases", label))
    add("  the task (Engine(profile=True) timed)", field("task_cpu_s"))
    add("  methods: system CPU", phase("worker_phases", METHODS_LABEL, 3))
    add("  methods: page faults per task (a count, not ms)",
        phase("worker_phases", METHODS_LABEL, 2), 1.0)
    rows.append(("**worker, other threads**", [""] * len(names)))
    add("  event loop (heartbeats, comms, dask's profiler)", field("worker_threads", "main"))
    add("  worker process, all threads", field("worker_cpu_s"))
    rows.append(("**this process (client + scheduler)**", [""] * len(names)))
    for _, _, label in CLIENT_PHASES:
        add(f"  {label}", phase("client_phases", label))
    add("  run_batch, main thread in all", field("client_threads", "main"))
    add("  IO loop (scheduler, client and nanny comms)", field("client_threads", "IO loop"))
    add("  this process, all threads", field("client_scheduler_cpu_s"))
    rows.append(("**the direct calls**", [""] * len(names)))
    add("  the pipeline called in this process", lambda r: [c for _, c in r["direct"]])
    add("  run_file called in this process", lambda r: r["body"])
    for _, _, label in TASK_PHASES:
        if label.startswith(("read the recording", "methods")):
            add(f"  run_file in this process: {label}", phase("body_phases", label))
    add("  run_file in this process: methods: system CPU", phase("body_phases", METHODS_LABEL, 3))
    add("  run_file in this process: methods: page faults per task (a count)",
        phase("body_phases", METHODS_LABEL, 2), 1.0)
    w = max(len(r[0]) for r in rows)
    out = [f"| {'ms of CPU per task':<{w}} | " + " | ".join(names) + " |",
           f"|{'-' * (w + 2)}|" + "|".join("-" * (len(v) + 2) for v in names) + "|"]
    out += [f"| {label:<{w}} | " + " | ".join(f"{c:>{len(v)}}" for c, v in zip(cells, names,
                                                                                  strict=True))
            + " |" for label, cells in rows]
    return "\n".join(out)
