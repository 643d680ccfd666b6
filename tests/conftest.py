"""Shared fixtures: the real datasets folder and the simulated replica (made once per worker)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = (REPO / ".." / "shared" / "data").resolve()


def data_dir(name: str) -> Path:
    """Path of a shared dataset folder, or skip the test with a clear reason."""
    p = SHARED_DATA / name
    if not p.is_dir():
        pytest.skip(f"real dataset {name!r} not found at {p} (see shared/data/README.md)")
    return p


@pytest.fixture(scope="session")
def replica_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The paper-replica scenario simulated with its own seed: folders calibration, path1..3."""
    from pocketnav.sim import REPLICA, load_scenario, simulate

    out = tmp_path_factory.mktemp("replica")
    simulate(load_scenario(REPLICA), out)
    return out
