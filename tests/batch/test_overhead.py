"""What a batch task costs beyond the pipeline: the workers' allocator setting, dask's periodic
work on an engine's LocalCluster, and what importing the tasks pulls in (``docs/batch.md``,
"Per-task overhead")."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from batch.test_batch import TINY  # the batch tests' small scenario (phone and watch)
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
    environment) unless told not to; the engine leaves it unset, but keeps a value the user set.
    Whatever the engine and the nanny put into this process's environment for the workers is
    taken out again when the engine closes."""
    assert WORKER_ENVIRON == {"MALLOC_TRIM_THRESHOLD_": None}
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with Engine("local", workers=1) as eng:
        assert set(eng.client.run(_environ, "MALLOC_TRIM_THRESHOLD_").values()) == {None}
        for key, value in DASK_CONFIG.items():  # the engine's dask settings reach the workers
            assert set(map(str, eng.client.run(_config, key).values())) == {str(value)}, key
    assert "MALLOC_TRIM_THRESHOLD_" not in os.environ
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "262144")
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    before = dict(os.environ)
    with Engine("local", workers=1) as eng:
        assert set(eng.client.run(_environ, "MALLOC_TRIM_THRESHOLD_").values()) == {"262144"}
        assert set(eng.client.run(_environ, "OMP_NUM_THREADS").values()) == {"1"}
    # what the engine and dask's nanny set here for the workers (OMP_NUM_THREADS,
    # PYTHONHASHSEED, ...) does not outlive the engine: the caller's environment is as it was
    assert dict(os.environ) == before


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




def _files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_the_workers_kept_model_gives_the_bytes_of_a_freshly_read_one(tmp_path: Path):
    """A recording tracked with the model a worker kept from earlier recordings is the recording
    tracked with the file read afresh, byte for byte; a changed file is read again."""
    import pocketnav.batch.tasks as t
    from pocketnav.csvio import file_sha256
    from pocketnav.model import save_model
    from pocketnav.pipeline import calibrate_and_tune
    from pocketnav.session import read_session
    from pocketnav.sim import load_scenario, simulate

    (tmp_path / "tiny.toml").write_text(TINY, encoding="utf-8")
    scen = load_scenario(tmp_path / "tiny.toml")
    a = simulate(scen, tmp_path / "a", seed=3)
    b = simulate(scen, tmp_path / "b", seed=4)
    model, _ = calibrate_and_tune([read_session(a["calibration"])], tune=False)
    mpath = tmp_path / "model.json"
    save_model(model, mpath)
    out = tmp_path / "out"
    ctx = {"out": str(out), "run_id": "t", "methods": ["imu", "wls-phone", "ekf-phone"],
           "evaluation": "landmarks", "model": str(mpath), "model_sha256": file_sha256(mpath)}

    def run(path: Path, name: str) -> dict:
        r = t.run_file({"name": name, "path": str(path), "key": "k"}, ctx)
        assert [row["status"] for row in r["rows"]] == ["ok"] * 3, r
        return r

    t._MODEL.clear()
    run(a["walk"], "rec")
    kept = next(iter(t._MODEL.values()))
    (out / "rec").rename(out / "cold")
    run(b["walk"], "other")
    run(a["walk"], "rec")
    assert list(t._MODEL.values()) == [kept]  # the same object: read once
    assert _files(out / "rec") == _files(out / "cold")
    save_model(model, mpath)  # the same content written again: a new modification time
    ctx["model_sha256"] = file_sha256(mpath)
    os.utime(mpath, ns=(1, 1))
    run(a["walk"], "third")
    assert len(t._MODEL) == 1 and next(iter(t._MODEL.values())) is not kept
