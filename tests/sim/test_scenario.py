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


USERS_BUILDING = """
[scenario]
name = "own-building"
[floor]
outline = [[0.0, 0.0], [50.0, 0.0], [50.0, 35.0], [0.0, 35.0]]
[[floor.walls]]
points = [[0.0, 17.5], [40.0, 17.5]]
{anchors}
[devices.phone.wifi]
[[paths]]
name = "walk"
waypoints = {waypoints}
"""


def _users(tmp_path, anchors=None, waypoints="[[2.0, 2.0], [45.0, 2.0], [45.0, 30.0]]"):
    xs = anchors or [(5.0 + 6 * i, 10.0 + (i % 2) * 15) for i in range(8)]
    a = "\n".join(f'[[anchors]]\nid = "ap{i}"\nx_m = {x}\ny_m = {y}' for i, (x, y) in enumerate(xs))
    p = tmp_path / "own.toml"
    p.write_text(USERS_BUILDING.format(anchors=a, waypoints=waypoints), encoding="utf-8")
    return p


def test_geometry_outside_the_floor_is_refused_naming_file_and_key(tmp_path):
    """Issue 16 (item 8): waypoints at x = 470 m on a 50 m floor and an access point at x = 4500 m
    were accepted."""
    from pocketnav.cli import main

    assert load_scenario(_users(tmp_path)).floor.area_m2 == pytest.approx(1750.0)
    p = _users(tmp_path, waypoints="[[2.0, 2.0], [470.0, 2.0], [470.0, 30.0]]")
    with pytest.raises(ConfigError, match=r"own\.toml: paths\[0\]\.waypoints\[1\]: waypoint \(470, "
                                          r"2\) m is 420\.0 m outside floor\.outline"):
        load_scenario(p)
    far = [(5.0 + 6 * i, 10.0) for i in range(7)] + [(4500.0, 10.0)]
    with pytest.raises(ConfigError, match=r"own\.toml: anchors\[7\]\.x_m: anchor at \(4500, 10\) m "
                                          r"is 4450 m outside floor\.outline \(at most 61 m"):
        load_scenario(_users(tmp_path, anchors=far))
    # an access point next door (20 m outside) is plausible
    near = [(5.0 + 6 * i, 10.0) for i in range(7)] + [(70.0, 10.0)]
    assert len(load_scenario(_users(tmp_path, anchors=near)).anchors) == 8
    # the CLI: one line, exit 2, no output
    rc = main(["simulate", str(_users(tmp_path, anchors=far)), "--out", str(tmp_path / "sim")])
    assert rc == 2 and not (tmp_path / "sim").exists()


def test_a_walk_that_leaves_an_l_shaped_floor_is_refused(raw):
    d = copy.deepcopy(raw)
    d["floor"]["outline"] = [[0, 0], [100, 0], [100, 20], [20, 20], [20, 60], [0, 60]]
    d["floor"]["walls"] = []
    d["anchors"] = d["anchors"][:3]
    for a in d["anchors"]:
        a["x_m"], a["y_m"] = 10.0, 10.0
    d["paths"] = [{"name": "walk", "waypoints": [[90, 10], [10, 10], [10, 50]]},
                  {"name": "cut", "waypoints": [[90, 10], [10, 50]]}]  # both ends inside
    with pytest.raises(ConfigError, match=r"paths\[1\]\.waypoints: the segment from waypoint 0 to 1 "
                                          "leaves floor.outline"):
        parse_scenario(d, "x.toml")
    d["paths"] = d["paths"][:1]
    assert parse_scenario(d, "x.toml").path_names == ["walk"]


def test_the_doc_lists_every_key_the_scenarios_use_and_the_required_sections():
    """Issue 16 (item 8): docs/scenarios.md never listed floor.outline or floor.walls[].points, nor
    said that [floor] and one [[anchors]] are required."""
    import re
    from pathlib import Path

    from pocketnav.sim.scenario import SCHEMA_GROUPS

    doc = (Path(__file__).resolve().parents[2] / "docs" / "scenarios.md").read_text(encoding="utf-8")
    tables = {}
    for title, body in re.findall(r"### `([^`]+)`[^\n]*\n\n(\|.*?)(?:\n\n|\Z)", doc, re.S):
        tables[title] = set(re.findall(r"^\| `([^`]+)` \|", body, re.M))
    assert set(tables) == {t for t, _, _ in SCHEMA_GROUPS}
    for title, _, keys in SCHEMA_GROUPS:
        assert tables[title] == set(keys), title  # docs and schema agree, both ways
    packaged = sorted((Path(__file__).resolve().parents[2] / "src" / "pocketnav" / "scenarios")
                      .glob("*.toml"))
    for f in packaged:
        d = tomllib.loads(f.read_text(encoding="utf-8"))
        used = {"[floor]": set(d["floor"]), "[[floor.walls]]": {k for w in d["floor"].get("walls", [])
                                                                 for k in w},
                "[[paths]]": {k for p in d["paths"] for k in p},
                "[[anchors]]": {k for a in d["anchors"] for k in a}}
        for title, keys in used.items():
            assert keys <= tables[title], (f.name, title, keys - tables[title])
    for needed in ("outline", "walls"):
        assert needed in tables["[floor]"]
    assert "points" in tables["[[floor.walls]]"]
    assert "### `[floor]` (required)" in doc and "### `[[anchors]]` (at least one required)" in doc
    assert "Required: `[scenario]` with `name`, `[floor]` with its `outline`, at least one " \
           "`[[anchors]]`" in doc
