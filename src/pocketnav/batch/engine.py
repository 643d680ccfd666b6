"""The task engine: Dask distributed, a progress line, bounded retries of dead workers.

:class:`Engine` opens a client on a ``LocalCluster`` (``scheduler="local"``: ``workers`` worker
processes with one thread each) or on any scheduler address (``tcp://HOST:PORT``: the cluster's own
workers). Tasks are plain functions run on the workers; a worker that dies during a task has the
task re-run on another worker up to ``retries`` times (the scheduler's ``allowed-failures``), after
which the task's result is a :class:`Failed` naming the cause. A task's own exceptions are its
business: the batch tasks catch them and return an error row, and :func:`map_tasks` turns any
other into a :class:`Failed`, so one bad task never stops the others.

Compiled kernels: every ``@njit`` kernel has ``cache=True``, so a worker process loads the machine
code numba wrote to disk (next to the package, or ``NUMBA_CACHE_DIR``) instead of compiling it
(workers compiling at once are safe: :mod:`pocketnav.jit`);
:func:`kernel_cache_stats` counts, in a worker, the kernels it compiled and the ones it loaded.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from pocketnav.errors import ConfigError

__all__ = ["Engine", "Failed", "Progress", "map_tasks", "kernel_cache_stats", "kernels_cached",
           "rss_mb", "DASK_CONFIG", "WORKER_ENVIRON"]

KERNEL_MODULES = ("pocketnav.fusion._kernels", "pocketnav.fusion.venue_ekf",
                  "pocketnav.imu._kernels", "pocketnav.imu._ukf_kernels", "pocketnav.rss._gmm_map",
                  "pocketnav.rss.wls")
"""The modules holding ``@njit(cache=True)`` kernels."""

LOG_LENGTH = 50
"""``distributed.admin.low-level-log-length`` of the engine's cluster and client: how many recent
messages, transitions and events each keeps for debugging (dask's default: 1,000)."""

DASK_CONFIG: dict[str, Any] = {
    "distributed.admin.low-level-log-length": LOG_LENGTH,
    "distributed.worker.daemon": False,
    "distributed.admin.tick.limit": "30s",
    "distributed.scheduler.work-stealing": True,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "500ms",
}
"""The dask settings of the engine's cluster and client (with ``allowed-failures`` from
``retries``). Besides :data:`LOG_LENGTH` and the settings the engine had from its start (worker
processes that are not daemons, dask's blocked-event-loop warning only past 30 s, work stealing
on), two of dask's periodic jobs, measured per task on short recordings
(``docs/batch.md``, "Per-task overhead"): the workers' sampling profiler (every 10 ms it walks the
running task's stack on the worker's event loop, for the dashboard's profile page, which the
engine's LocalCluster does not serve: ``dashboard_address=None``) is off, and the event loops'
tick (each server's check that its loop is not blocked, every 20 ms by default; it only feeds
that warning and the dashboard) runs every 500 ms, as dask's own test clusters run it. The two
together, chosen among the defaults, a 100 ms or 500 ms tick and a profiler every 100 ms or off
(two rounds each, ``bench_task_overhead``): the lowest CPU outside the tasks in both rounds."""

WORKER_ENVIRON = {"MALLOC_TRIM_THRESHOLD_": None}
"""``distributed.nanny.pre-spawn-environ`` entries of the LocalCluster's workers. Dask's default
sets ``MALLOC_TRIM_THRESHOLD_=65536`` so that a worker hands freed memory back to the system at
once; setting it also switches off glibc's adaptive ``mmap`` threshold, so every array above
128 kB a task makes is mapped and unmapped again and its pages faulted in afresh: on a short
recording 2,400-2,800 page faults and ~10 ms of system CPU per task, the same pipeline calls 10-20 %
slower on the worker than in this process (``docs/batch.md``, "Per-task overhead"). ``None``
leaves the variable unset (glibc's default, as in the process calling the pipeline directly); a
value already in the environment is inherited as before. A batch's worker runs short tasks with
no memory limit (``memory_limit=0``), so what the trim saves is not needed to pause or restart
it."""


@dataclass(frozen=True)
class Failed:
    """A task that produced no result: why (``worker died ...`` or the exception)."""

    key: str
    reason: str


def rss_mb() -> float:
    """This process's resident memory (MB)."""
    import psutil

    return float(psutil.Process().memory_info().rss) / 1e6


def _fmt_s(s: float) -> str:
    s = max(0.0, s)
    return f"{int(s // 3600)}h{int(s % 3600 // 60):02d}m" if s >= 3600 else \
        f"{int(s // 60)}m{int(s % 60):02d}s"


class Progress:
    """Counts, elapsed and time left on stderr: one rewritten line on a terminal, else a plain line
    at most every ``every_s`` seconds (and at the end), so a CI log stays short."""

    def __init__(self, total: int, what: str = "recordings", enabled: bool = True,
                 stream: Any = None, every_s: float = 10.0) -> None:
        self.total, self.what, self.enabled = total, what, enabled
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every_s = every_s
        self.done = self.failed = self.reused = 0
        self.t0 = time.perf_counter()
        self._last = -1e9

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        ran = self.done - self.reused
        left = self.total - self.done
        eta = "?" if ran == 0 else _fmt_s(el / ran * left)
        w = 24
        fill = int(w * self.done / max(self.total, 1))
        return (f"[{'#' * fill}{'.' * (w - fill)}] {self.done}/{self.total} {self.what} "
                f"({self.reused} reused, {self.failed} failed) elapsed {_fmt_s(el)}, left {eta}")

    def update(self, n: int = 1, failed: bool = False, reused: bool = False) -> None:
        self.done += n
        self.failed += n if failed else 0
        self.reused += n if reused else 0
        if not self.enabled:
            return
        now = time.perf_counter()
        last = self.done >= self.total
        if self.tty:
            print("\r" + self.line(), end="\n" if last else "", file=self.stream, flush=True)
        elif last or now - self._last >= self.every_s:
            print(self.line(), file=self.stream, flush=True)
            self._last = now


class Engine:
    """A Dask client for the length of a ``with`` block (module docstring).

    Parameters
    ----------
    scheduler : str
        ``"local"`` (a LocalCluster on this machine) or a scheduler address ``tcp://HOST:PORT``.
    workers : int
        Worker processes of the LocalCluster (ignored with an address).
    retries : int
        Re-runs of a task whose worker died.
    processes : bool
        LocalCluster only: ``False`` runs the workers as threads of this process (tests).
    profile : bool
        Record every task's CPU time and the graph (:mod:`pocketnav.batch.profile`,
        :meth:`profile`).
    """

    def __init__(self, scheduler: str = "local", workers: int = 2, retries: int = 2,
                 processes: bool = True, profile: bool = False) -> None:
        if int(workers) < 1:
            raise ConfigError(f"workers must be >= 1, got {workers!r}")
        if scheduler != "local" and not scheduler.startswith(("tcp://", "tls://", "inproc://")):
            raise ConfigError(f"scheduler must be 'local' or an address tcp://HOST:PORT, got "
                              f"{scheduler!r}")
        self.scheduler, self.workers, self.retries = scheduler, int(workers), int(retries)
        self.processes = processes
        self._graph: dict[str, dict[str, Any]] | None = {} if profile else None
        self.client: Any = None
        self.cluster: Any = None
        self._cfg: Any = None
        self._environ: dict[str, str] | None = None

    def __enter__(self) -> Engine:
        import dask
        from distributed import Client, LocalCluster

        # the caller's environment as it was: dask's nanny writes its pre-spawn variables
        # (PYTHONHASHSEED, the thread counts, ...) into this process's os.environ to pass them
        # to its worker, and left them there; __exit__ puts the environment back
        self._environ = dict(os.environ)

        # LOG_LENGTH: every client, scheduler and worker stream keeps its last messages (each
        # update-graph / compute-task message holds the task's arguments) and the scheduler its
        # last transitions and events; at dask's 1,000 each, a long batch's scheduler process grew
        # until the logs were full (docs/batch.md, "Scale")
        self._cfg = dask.config.set({**DASK_CONFIG,
                                     "distributed.scheduler.allowed-failures": self.retries,
                                     **{f"distributed.nanny.pre-spawn-environ.{k}": v
                                        for k, v in WORKER_ENVIRON.items()}})
        self._cfg.__enter__()
        try:
            if self.scheduler == "local":
                # workers inherit this environment: one BLAS thread each, as the studies use
                os.environ.setdefault("OMP_NUM_THREADS", "1")
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                            processes=self.processes, dashboard_address=None,
                                            memory_limit=0, silence_logs=logging.ERROR)
                self.client = Client(self.cluster)
            else:
                self.client = Client(self.scheduler, timeout="20s")
        except BaseException:
            self.__exit__(*sys.exc_info())
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        for obj in (self.client, self.cluster):
            if obj is not None:
                try:
                    obj.close()
                except Exception:  # noqa: BLE001 - closing a broken cluster must not mask exc
                    pass
        self.client = self.cluster = None
        if self._cfg is not None:
            self._cfg.__exit__(None, None, None)
            self._cfg = None
        if self._environ is not None:
            for key in set(os.environ) - set(self._environ):
                del os.environ[key]
            os.environ.update(self._environ)
            self._environ = None

    @property
    def n_workers(self) -> int:
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def submit(self, fn: Callable[..., Any], *args: Any, key: str, priority: int = 0) -> Any:
        """One task (``args`` may hold other tasks' futures: it waits for them); of the tasks
        ready to run, those of higher ``priority`` start first, then the earliest submitted."""
        if self._graph is not None:
            from distributed import Future

            from pocketnav.batch.profile import timed

            deps = [str(a.key) for a in args if isinstance(a, Future)]
            self._graph[key] = {"deps": deps, "priority": priority, "order": len(self._graph)}
            return self.client.submit(timed, fn, key, *args, key=key, pure=False,
                                      priority=priority)
        return self.client.submit(fn, *args, key=key, pure=False, priority=priority)

    def profile(self) -> dict[str, dict[str, Any]]:
        """With ``profile=True``: every task submitted since the last call, ``{key: {"deps",
        "priority", "order", "cpu_s", "start", "stop", "worker"}}`` (the CPU time and the wall
        start / stop of the task's function on its worker, :func:`pocketnav.batch.profile.timed`;
        a task that never ran has no ``cpu_s``)."""
        from pocketnav.batch.profile import take_times

        if self._graph is None:
            raise ConfigError("Engine.profile: the engine was not opened with profile=True")
        out, self._graph = self._graph, {}
        for w, times in self.client.run(take_times).items():
            for k, (cpu, t0, t1) in times.items():
                if k in out:
                    out[k].update({"cpu_s": cpu, "start": t0, "stop": t1, "worker": str(w)})
        return out

    def results(self, submit: Iterable[Callable[[], Any]], window: int = 0
                ) -> Iterator[tuple[str, Any]]:
        """``(key, result or Failed)`` as the tasks finish, each result released at once.
        ``submit`` yields functions that each submit one unit of work and return the future to
        wait for; at most ``window`` of them are in flight (0: all at once)."""
        from distributed import KilledWorker, as_completed

        pending = iter(submit)
        ac = as_completed()

        def push() -> bool:
            nxt = next(pending, None)
            if nxt is None:
                return False
            ac.add(nxt())
            return True

        n = 0
        while (window <= 0 or n < window) and push():
            n += 1
        for fut in ac:
            key = str(fut.key)
            try:
                res = fut.result()
            except KilledWorker:
                res = Failed(key, f"the worker died {self.retries + 1} time(s) while running it "
                                  "(out of memory, killed, or a crash in compiled code)")
            except Exception as exc:  # noqa: BLE001 - the task's own exception: its error entry
                res = Failed(key, f"{type(exc).__name__}: {exc}")
            fut.release()
            del fut
            push()
            yield key, res

    def kernel_stats(self) -> dict[str, dict[str, Any]]:
        """:func:`kernel_cache_stats` of every worker (``{worker: {...}}``)."""
        return {str(k): v for k, v in self.client.run(kernel_cache_stats).items()}


def map_tasks(fn: Callable[..., Any], items: dict[str, tuple[Any, ...]], workers: int = 2,
              scheduler: str = "local", retries: int = 2, progress: Progress | None = None,
              processes: bool = True) -> dict[str, Any]:
    """Run ``fn(*args)`` for every ``key: args`` on an :class:`Engine`; ``{key: result or
    Failed}`` in the order of ``items``."""
    out: dict[str, Any] = {}
    with Engine(scheduler, workers, retries, processes) as eng:
        thunks = (lambda k=k, a=a: eng.submit(fn, *a, key=k) for k, a in items.items())
        for key, res in eng.results(thunks):
            out[key] = res
            if progress is not None:
                progress.update(failed=isinstance(res, Failed))
    return {k: out[k] for k in items}


def kernel_cache_stats() -> dict[str, Any]:
    """In this process: how many pocketnav ``@njit`` kernels (x signatures) were compiled here (a
    cache miss: machine code built and written to the cache) and loaded from the on-disk cache,
    the names of the compiled ones, and the process id."""
    compiled = loaded = 0
    names = []
    for d in _dispatchers([n for n in list(sys.modules) if n.startswith("pocketnav")]):
        st = d.stats
        compiled += sum(st.cache_misses.values())
        loaded += sum(st.cache_hits.values())
        if st.cache_misses:
            names.append(f"{d.py_func.__module__}.{d.py_func.__name__}")
    return {"compiled": compiled, "loaded": loaded, "pid": os.getpid(),
            "compiled_kernels": sorted(names)}


def _dispatchers(modules: Iterable[str]) -> list[Any]:
    from numba.core.registry import CPUDispatcher

    seen: dict[int, Any] = {}
    for name in modules:
        mod = sys.modules.get(name)
        for obj in list(vars(mod).values()) if mod is not None else []:
            if isinstance(obj, CPUDispatcher):
                seen.setdefault(id(obj), obj)
    return list(seen.values())


def kernels_cached() -> bool:
    """Whether the on-disk kernel cache has been filled (any kernel has a cache index); when it
    is empty (a fresh install, a new ``NUMBA_CACHE_DIR``) the batch runs its first recording alone
    so that one worker compiles and the others load (two cold workers would each compile every
    kernel). A partly filled cache (kernels no run has used yet) is not waited for: a kernel
    first met by two workers at once may compile in both, which ``kernels`` in ``batch.json``
    shows."""
    import importlib

    for m in KERNEL_MODULES:
        importlib.import_module(m)
    for d in _dispatchers(KERNEL_MODULES):
        cache = getattr(d, "_cache", None)
        index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
        if index is not None and os.path.exists(index):
            return True
    return False
