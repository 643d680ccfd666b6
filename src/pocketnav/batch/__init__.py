"""Many recordings at once: ``pocketnav batch`` on Dask distributed (``docs/batch.md``).

- :mod:`pocketnav.batch.spec`: the TOML spec and its schema;
- :mod:`pocketnav.batch.engine`: the Dask engine (LocalCluster or a scheduler address), progress,
  bounded retries, the kernel-cache counts; :func:`map_tasks` for the drivers (``validate``) and
  the studies;
- :mod:`pocketnav.batch.tasks`: the recording tasks run on the workers;
- :mod:`pocketnav.batch.store`: the per-recording folders, manifests and the table;
- :mod:`pocketnav.batch.run`: :func:`run_batch`, the command.
- :mod:`pocketnav.batch.profile`: each task's CPU time, the graph's critical path and the
  speed-up its list schedule allows (``Engine(profile=True)``).

The names below are imported on first use (PEP 562): a worker unpickling a task of
:mod:`pocketnav.batch.tasks` imports this package, and the spec's schema (which imports the
simulator, SciPy included) is not what a logfile's task needs: ~0.9 s of CPU per worker process
(``docs/batch.md``, "Per-task overhead").
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pocketnav.lazy import lazy_exports

if TYPE_CHECKING:
    from pocketnav.batch.engine import Engine, Failed, Progress, map_tasks
    from pocketnav.batch.run import format_summary, run_batch
    from pocketnav.batch.spec import BatchSpec, load_spec, parse_spec

__all__ = ["Engine", "Failed", "Progress", "map_tasks", "run_batch", "format_summary",
           "BatchSpec", "load_spec", "parse_spec"]

_WHERE = {"Engine": "engine", "Failed": "engine", "Progress": "engine", "map_tasks": "engine",
          "run_batch": "run", "format_summary": "run",
          "BatchSpec": "spec", "load_spec": "spec", "parse_spec": "spec"}


__getattr__, __dir__ = lazy_exports(__name__, _WHERE, __all__)
