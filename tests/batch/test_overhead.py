"""What a batch task costs beyond the pipeline: the workers' allocator setting, dask's periodic
work on an engine's LocalCluster, and what importing the tasks pulls in (``docs/batch.md``,
"Per-task overhead")."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from pocketnav.batch import Engine
from pocketnav.batch.engine import DASK_CONFIG, WORKER_ENVIRON


def _environ(name: str) -> str | None:
    return os.environ.get(name)


def _config(key: str) -> object:
    import dask

    return dask.config.get(key)


def test_local_workers_keep_glibcs_adaptive_malloc_and_an_inherited_setting(
        monkeypatch: pytest.MonkeyPatch):
    """Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in every worker (and in this process's
    environment) unless told not to; the engine leaves it unset, but keeps a value the user set."""
    assert WORKER_ENVIRON == {"MALLOC_TRIM_THRESHOLD_": None}
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with Engine("local", workers=1) as eng:
        assert set(eng.client.run(_environ, "MALLOC_TRIM_THRESHOLD_").values()) == {None}
        for key, value in DASK_CONFIG.items():  # the engine's dask settings reach the workers
            assert set(map(str, eng.client.run(_config, key).values())) == {str(value)}, key
    assert "MALLOC_TRIM_THRESHOLD_" not in os.environ
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "262144")
    with Engine("local", workers=1) as eng:
        assert set(eng.client.run(_environ, "MALLOC_TRIM_THRESHOLD_").values()) == {"262144"}


def test_a_worker_importing_the_tasks_does_not_import_the_simulator():
    """A logfile's task needs the pipeline, not the spec's schema (which imports the simulator);
    the package's names are still there on first use."""
    code = ("import sys; import pocketnav.batch.tasks; "
            "assert 'pocketnav.sim' not in sys.modules, 'sim imported'; "
            "assert 'pocketnav.batch.spec' not in sys.modules, 'spec imported'; "
            "from pocketnav.batch import Engine, Failed, Progress, map_tasks, run_batch, "
            "format_summary, BatchSpec, load_spec, parse_spec; "
            "import pocketnav.batch as b; assert sorted(b.__all__) == sorted(set(b.__all__)); "
            "assert all(callable(getattr(b, n)) for n in b.__all__)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert r.returncode == 0, r.stderr
    import pocketnav.batch as b

    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        b.nope  # noqa: B018
