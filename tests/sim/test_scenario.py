"""Scenario files: validation names the key; the replica has the paper's geometry."""

from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

from pocketnav.errors import ConfigError
from pocketnav.sim import REPLICA, load_scenario, parse_scenario
from pocketnav.sim.geometry import build_path, walked_length_m, wall_loss_db


@pytest.fixture(scope="module")
def raw() -> dict:
    return tomllib.loads(REPLICA.read_text(encoding="utf-8"))


def test_replica_geometry():
    sc = load_scenario(REPLICA)
    assert sc.floor.area_m2 == pytest.approx(6000.0, rel=0.05)
    assert len(sc.anchors) == 14
    assert sc.path_names == ["calibration", "path1", "path2", "path3"]
    for name, want in (("path1", 620.0), ("path2", 420.0), ("path3", 338.0)):
        got = walked_length_m(sc.path(name).xy_m, sc.walker.turn_radius_m)
        assert abs(got - want) <= 0.01 * want, (name, got)
    # the calibration walk is its own route: it is not one of the evaluation paths
    cal = sc.path("calibration").xy_m
    for name in ("path1", "path2", "path3"):
        p = sc.path(name).xy_m
        assert p.shape != cal.shape or not np.allclose(p, cal)
    assert len(sc.floor.segments_m) > 20
    assert len(sc.sha256) == 64


def _bad(raw: dict, edit, match: str, tmp_path=None):  # noqa: ANN001
    d = copy.deepcopy(raw)
    edit(d)
    with pytest.raises(ConfigError, match=match):
        parse_scenario(d, "x.toml")


def test_validation_names_the_key(raw):
    _bad(raw, lambda d: d["walker"].__setitem__("speed_mps", -1.0), r"walker\.speed_mps: expected >= 0\.2")
    _bad(raw, lambda d: d["walker"].__setitem__("sped_mps", 1.0), r"walker\.sped_mps: unknown key")
    _bad(raw, lambda d: d["radio"].__setitem__("exponent", "two"), r"radio\.exponent: expected a number")
    _bad(raw, lambda d: d["anchors"][3].__setitem__("id", "AP01"), r"anchors\[3\]\.id: duplicate")
    _bad(raw, lambda d: d["anchors"][0].pop("x_m"), r"anchors\[0\]\.x_m: required")
    _bad(raw, lambda d: d["paths"][1].__setitem__("placement", "hand"), r"paths\[1\]\.placement")
    _bad(raw, lambda d: d["paths"][1].__setitem__("nominal_length_m", 700.0),
         r"paths\[1\]\.nominal_length_m: 700 m but the waypoints")
    _bad(raw, lambda d: d["paths"][2].__setitem__("name", "path1"), r"paths\[2\]\.name: duplicate")
    turnaround = copy.deepcopy(raw)  # a turn-around is a valid walk (walked as two half turns)
    turnaround["paths"][0]["waypoints"] = [[1, 1], [10, 1], [1, 1.5]]
    assert parse_scenario(turnaround).paths[0].xy_m.shape == (3, 2)
    _bad(raw, lambda d: d["paths"][0].__setitem__("waypoints", [[0, 0], ["a", 0]]),
         r"paths\[0\]\.waypoints\[1\]")
    _bad(raw, lambda d: d["paths"][0].__setitem__("gyro_turn_on_bias_dps", [1, 2]),
         r"paths\[0\]\.gyro_turn_on_bias_dps: expected three numbers")
    _bad(raw, lambda d: d["devices"]["phone"]["imu"].__setitem__("rate_hz", 0),
         r"devices\.phone\.imu\.rate_hz")
    _bad(raw, lambda d: d.pop("floor"), r"floor: required")
    _bad(raw, lambda d: d.__setitem__("extra", {}), r"extra: unknown top-level")


def test_load_errors(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_scenario(tmp_path / "nope.toml")
    p = tmp_path / "bad.toml"
    p.write_text("[scenario\nname=1\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="TOML syntax error"):
        load_scenario(p)


def test_fillet_path_is_continuous_and_passes_near_corners():
    wp = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 5.0], [2.0, 5.0]])
    g = build_path(wp, 1.0)
    s = np.linspace(0, g.length_m, 20001)
    x, y, h = g.at(s)
    step = np.hypot(np.diff(x), np.diff(y))
    assert np.allclose(step, s[1] - s[0], rtol=1e-6, atol=1e-9)  # unit-speed parametrisation
    assert np.max(np.abs(np.diff(h))) <= (s[1] - s[0]) / 1.0 + 1e-9  # continuous, turn rate 1/r
    # exact length: straight sum minus (2 tan(45) - pi/2) r per 90 deg turn
    assert g.length_m == pytest.approx(23.0 - 2 * (2.0 - np.pi / 2), abs=1e-9)
    xw, yw, _ = g.at(g.waypoint_s_m)
    assert np.all(np.hypot(xw - wp[:, 0], yw - wp[:, 1]) <= (np.sqrt(2) - 1) + 1e-9)


def test_wall_crossings():
    walls = np.array([[5.0, -1.0, 5.0, 1.0], [7.0, -1.0, 7.0, 1.0]])
    a = np.array([[0.0, 0.0], [0.0, 0.0], [6.0, 0.0]])
    b = np.array([[10.0, 0.0], [4.0, 0.0], [6.0, 5.0]])
    got = wall_loss_db(a, b, walls, np.array([3.0, 5.0]))
    assert got.tolist() == [8.0, 0.0, 0.0]


def test_schema_doc_is_current():
    """docs/scenarios.md carries the key tables generated from the code."""
    from pathlib import Path

    from pocketnav.sim.scenario import schema_markdown

    doc = (Path(__file__).resolve().parents[2] / "docs" / "scenarios.md").read_text(encoding="utf-8")
    assert schema_markdown() in doc
