"""The scenario simulator: the paper's building, the walker, the pocket IMU and two WiFi receivers.

Public API (``docs/simulator.md``, schema in ``docs/scenarios.md``):

- :data:`REPLICA`: the packaged replica of the paper's validation scenario,
- :func:`load_scenario`: read and validate a scenario TOML file,
- :func:`simulate`: write one session folder per walk (``calibration``, ``path1`` ... for the replica),
- :func:`simulate_session`: one walk in memory.
"""

from __future__ import annotations

from pathlib import Path

from pocketnav.sim.engine import component_rng, simulate, simulate_session
from pocketnav.sim.scenario import PLACEMENTS, Floor, Scenario, load_scenario, parse_scenario

REPLICA = Path(__file__).resolve().parent.parent / "scenarios" / "paper-replica.toml"
"""Path of the packaged ``scenarios/paper-replica.toml``."""

__all__ = ["PLACEMENTS", "REPLICA", "Floor", "Scenario", "component_rng", "load_scenario",
           "parse_scenario", "simulate", "simulate_session"]
