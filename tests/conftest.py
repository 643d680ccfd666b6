"""Shared fixtures: the real datasets folder and the simulated replica (made once per worker)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = (REPO / ".." / "shared" / "data").resolve()


def _missing(msg: str) -> None:
    """Skip with ``msg``, or FAIL when the environment variable ``CI`` is set (a CI run must not go
    green on skipped real-data tests)."""
    if os.environ.get("CI"):
        pytest.fail(f"CI is set and {msg}", pytrace=False)
    pytest.skip(msg)


def require_data(p: Path, what: str) -> Path:
    """``p`` when it exists; otherwise skip the test (fail it when ``CI`` is set)."""
    if not p.exists():
        _missing(f"{what} not found at {p} (see shared/data/README.md)")
    return p


def data_dir(name: str) -> Path:
    """Path of a shared dataset folder; skips when missing, fails when ``CI`` is set."""
    p = SHARED_DATA / name
    if not p.is_dir():
        _missing(f"real dataset {name!r} not found at {p} (see shared/data/README.md)")
    return p


def load_script(name: str):  # noqa: ANN201 - the script's module
    """``scripts/<name>.py`` imported as a module (once: ``sys.modules`` keeps it), for the
    tests of a script's functions."""
    import importlib.util
    import sys

    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def replica_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The paper-replica scenario simulated with its own seed: folders calibration, path1..3."""
    from pocketnav.sim import REPLICA, load_scenario, simulate

    out = tmp_path_factory.mktemp("replica")
    simulate(load_scenario(REPLICA), out)
    return out
