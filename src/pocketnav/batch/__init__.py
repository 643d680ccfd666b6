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
"""

from pocketnav.batch.engine import Engine, Failed, Progress, map_tasks
from pocketnav.batch.run import format_summary, run_batch
from pocketnav.batch.spec import BatchSpec, load_spec, parse_spec

__all__ = ["Engine", "Failed", "Progress", "map_tasks", "run_batch", "format_summary",
           "BatchSpec", "load_spec", "parse_spec"]
