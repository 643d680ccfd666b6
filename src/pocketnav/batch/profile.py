"""What a batch's task graph allows: each task's CPU time, the critical path, a list schedule.

Wall-clock speed-ups on a shared machine say as much about the other jobs as about the batch. This
module gives the load-independent part: an :class:`~pocketnav.batch.engine.Engine` opened with
``profile=True`` runs every task through :func:`timed`, which records the task's own CPU time
(``time.thread_time`` of the thread running it: what another process on the same core does not
add to) and its wall start and stop; the engine also records each task's dependencies, priority
and submission order (:meth:`~pocketnav.batch.engine.Engine.profile`). From one run's durations
and that graph:

- :func:`critical_path`: the longest chain of dependent tasks (no number of workers finishes
  sooner);
- :func:`list_schedule`: the makespan of ``n`` workers that, whenever one is free, start the ready
  task the scheduler would pick first (highest priority, then the earliest submitted), with no
  time for moving data or scheduling: the structural bound of the graph's speed-up on ``n``
  workers, ``sum / makespan``.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["timed", "take_times", "critical_path", "list_schedule", "predicted"]

_TIMES: dict[str, tuple[float, float, float]] = {}
"""In a worker process: task key -> (thread CPU s, wall start, wall stop) of the tasks run here."""


def timed(fn: Callable[..., Any], key: str, *args: Any) -> Any:
    """Run ``fn(*args)`` and record its CPU time under ``key`` in this process."""
    c0, t0 = time.thread_time(), time.time()
    try:
        return fn(*args)
    finally:
        _TIMES[key] = (time.thread_time() - c0, t0, time.time())


def take_times() -> dict[str, tuple[float, float, float]]:
    """The times :func:`timed` recorded in this process since the last call (and forget them)."""
    out = dict(_TIMES)
    _TIMES.clear()
    return out


def critical_path(tasks: Mapping[str, Mapping[str, Any]]) -> tuple[float, list[str]]:
    """The longest chain of ``tasks`` (``{key: {"deps": [...], "cpu_s": float}}``) by summed
    ``cpu_s``: its length and its keys, first to last."""
    best: dict[str, tuple[float, str | None]] = {}

    def length(k: str) -> float:
        if k not in best:
            deps = [d for d in tasks[k]["deps"] if d in tasks]
            prev = max(deps, key=length, default=None)
            best[k] = ((length(prev) if prev else 0.0) + float(tasks[k]["cpu_s"]), prev)
        return best[k][0]

    if not tasks:
        return 0.0, []
    end = max(tasks, key=length)
    chain: list[str] = []
    k: str | None = end
    while k is not None:
        chain.append(k)
        k = best[k][1]
    return best[end][0], chain[::-1]


def list_schedule(tasks: Mapping[str, Mapping[str, Any]], n_workers: int
                  ) -> tuple[float, dict[str, tuple[int, float, float]]]:
    """The makespan of ``n_workers`` greedy workers on ``tasks`` (``{key: {"deps", "cpu_s",
    "priority", "order"}}``): a free worker starts the ready task of highest ``priority``, then
    lowest ``order``; a task is ready when all its dependencies have finished. Returns the
    makespan and ``{key: (worker, start, stop)}``."""
    if n_workers < 1:
        raise ValueError(f"n_workers must be >= 1, got {n_workers}")
    waiting = {k: {d for d in t["deps"] if d in tasks} for k, t in tasks.items()}
    users: dict[str, list[str]] = {k: [] for k in tasks}
    for k, deps in waiting.items():
        for d in deps:
            users[d].append(k)
    ready = [(-int(tasks[k].get("priority", 0)), int(tasks[k]["order"]), k)
             for k, deps in waiting.items() if not deps]
    heapq.heapify(ready)
    running: list[tuple[float, int, str]] = []  # (stop, worker, key)
    free = list(range(n_workers))
    now = 0.0
    out: dict[str, tuple[int, float, float]] = {}
    while ready or running:
        while ready and free:
            _, _, k = heapq.heappop(ready)
            w = free.pop(0)
            stop = now + float(tasks[k]["cpu_s"])
            out[k] = (w, now, stop)
            heapq.heappush(running, (stop, w, k))
        if not running:
            break
        now, w, k = heapq.heappop(running)
        done = [(w, k)]
        while running and running[0][0] == now:  # every task finishing at this instant
            _, w2, k2 = heapq.heappop(running)
            done.append((w2, k2))
        for w, k in done:
            free.append(w)
            for u in users[k]:
                waiting[u].discard(k)
                if not waiting[u]:
                    heapq.heappush(ready, (-int(tasks[u].get("priority", 0)),
                                           int(tasks[u]["order"]), u))
        free.sort()
    if len(out) != len(tasks):
        raise ValueError("the task graph has a cycle or a dependency on a task never run")
    return now, out


def predicted(tasks: Mapping[str, Mapping[str, Any]], n_workers: int = 2) -> dict[str, Any]:
    """The graph's structural figures: the tasks' summed CPU, the critical path, the
    ``n_workers`` list-schedule makespan and the speed-up it allows (summed CPU / makespan), and
    the summed CPU by kind of task (the key's part before ``/``)."""
    total = sum(float(t["cpu_s"]) for t in tasks.values())
    cp, chain = critical_path(tasks)
    span, _ = list_schedule(tasks, n_workers)
    kinds: dict[str, float] = {}
    for k, t in tasks.items():
        kind = k.split("/", 1)[0]
        kinds[kind] = kinds.get(kind, 0.0) + float(t["cpu_s"])
    return {"n_tasks": len(tasks), "cpu_total_s": total, "critical_path_s": cp,
            "critical_path": chain, f"makespan_{n_workers}_workers_s": span,
            "predicted_speedup": total / span if span > 0 else None,
            "cpu_by_kind_s": {k: round(v, 3) for k, v in sorted(kinds.items())}}
