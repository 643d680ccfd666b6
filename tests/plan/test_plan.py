"""The deployment planner (docs/planner.md): the bounds against hand-computed cases, the kernels
against the simulator's geometry, the greedy search, and the errors on bad input."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.plan.bounds import point_terms, posterior_bound, trace_bound, wall_losses
from pocketnav.plan.building import (
    Building,
    FloorPlan,
    PdrNoise,
    Receiver,
    Transmitters,
    from_scenario,
    segment_distance_m,
)
from pocketnav.plan.placement import greedy, grid_candidates, objective_of, read_candidates
from pocketnav.sim import REPLICA, load_scenario
from pocketnav.sim.geometry import wall_loss_db

SMALL = REPLICA.parent / "small-office.toml"
SIG = 4.0
RX = Receiver("phone", 0.0, -500.0, 0.0, 0.0, 0.0, 0.0)  # hears everything, no fading or body


def _open_building(xy: np.ndarray, alpha: float = 2.0) -> Building:
    k = len(xy)
    tx = Transmitters(tuple(f"T{i}" for i in range(k)), np.zeros(k, np.int64), np.asarray(xy, float),
                      np.full(k, -30.0), np.full(k, alpha), np.full(k, SIG), np.zeros(k))
    fl = FloorPlan(0, (-50.0, -50.0, 50.0, 50.0), np.array([[-50, -50], [50, -50], [50, 50], [-50, 50]],
                                                           float), np.zeros((0, 4)), np.zeros(0),
                   np.zeros((0, 4)))
    pdr = PdrNoise(0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    return Building("t", "scenario", "t", "", (fl,), tx, (RX,), 1.0, 0.5, 0.0, 4.0, (), pdr, 1.0)


def test_position_bound_and_gdop_of_three_anchors_at_120_degrees() -> None:
    r, alpha = 10.0, 2.0
    ang = np.radians([0.0, 120.0, 240.0])
    b = _open_building(np.column_stack([r * np.cos(ang), r * np.sin(ang)]), alpha)
    t = point_terms(b, 0, np.zeros((1, 2)), np.zeros(1), b.transmitters, (RX,))
    # by hand: sum u u^T = 3/2 I, g = 10 alpha / (ln 10 r), J = 3/2 g^2 / sigma^2 I (sigma^2 with
    # the 1/12 dB^2 of the integer rounding): CRLB = sqrt(tr J^-1) = sqrt(4/3) sigma / g
    sigma = np.sqrt(SIG ** 2 + 1.0 / 12.0)
    g = 10.0 * alpha / (np.log(10.0) * r)
    assert trace_bound(t["info"][:, 0])[0] == pytest.approx(np.sqrt(4.0 / 3.0) * sigma / g, rel=1e-9)
    assert trace_bound(t["geo"][:, 0], cap=np.inf)[0] == pytest.approx(np.sqrt(4.0 / 3.0), rel=1e-9)
    assert t["heard"][0, 0] == pytest.approx(3.0) and t["p3"][0, 0] == pytest.approx(1.0)


def test_gdop_of_a_square_is_one_and_of_collinear_anchors_infinite() -> None:
    sq = _open_building(np.array([[10.0, 0.0], [0.0, 10.0], [-10.0, 0.0], [0.0, -10.0]]))
    t = point_terms(sq, 0, np.zeros((1, 2)), None, sq.transmitters, (RX,))
    assert trace_bound(t["geo"][:, 0], cap=np.inf)[0] == pytest.approx(1.0, rel=1e-9)
    line = _open_building(np.array([[10.0, 0.0], [20.0, 0.0], [-10.0, 0.0]]))
    t = point_terms(line, 0, np.zeros((1, 2)), None, line.transmitters, (RX,))
    assert trace_bound(t["geo"][:, 0], cap=np.inf)[0] == np.inf


def test_heard_share_is_the_poisson_binomial_tail_of_each_transmitters_probability() -> None:
    b = from_scenario(load_scenario(REPLICA))
    rx = b.receiver_set(("phone",))
    xy = np.array([[30.0, 9.5], [70.0, 45.0], [5.0, 55.0]])
    t = point_terms(b, 0, xy, np.array([0.3, 2.0, -1.0]), b.transmitters, rx)
    for i in range(len(xy)):
        q = t["q_first"][i]
        below = sum(np.prod([q[j] if j in on else 1.0 - q[j] for j in range(len(q))])
                    for n in range(3) for on in itertools.combinations(range(len(q)), n))
        want = 1.0 - below  # P(>= 3) = 1 - P(0, 1 or 2 heard), by enumeration
        assert t["p3"][i, 0] == pytest.approx(want, abs=1e-12)
        assert t["heard"][i, 0] == pytest.approx(q.sum())


def test_wall_losses_match_the_simulators_crossing_test() -> None:
    b = from_scenario(load_scenario(REPLICA))
    rng = np.random.default_rng(3)
    p = rng.uniform([0, 0], [100, 60], size=(300, 2))
    a = b.transmitters.xy_m
    got = wall_losses(b, 0, p, a)
    f = b.floor(0)
    want = wall_loss_db(np.repeat(p, len(a), axis=0), np.tile(a, (len(p), 1)), f.segments_m,
                        f.segment_loss_db).reshape(len(p), len(a))
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert got.max() > 10.0


def test_posterior_bound_of_a_standing_receiver_is_the_information_sum() -> None:
    n = 5
    info = np.tile([2.0, 0.0, 0.5], (n, 1))
    pdr = PdrNoise(0.0, 0.0, 1e-9, 0.0, 1.0, 1e-9)
    got = posterior_bound(np.zeros((n, 2)), np.zeros(n), info, pdr)
    k = np.arange(1, n + 1)
    want = np.sqrt(1.0 / (1.0 + 2.0 * k) + 1.0 / (1.0 + 0.5 * k))
    np.testing.assert_allclose(got, want, rtol=1e-6)


def _small(oob: tuple = ()) -> Building:
    return from_scenario(load_scenario(SMALL), oob)


@pytest.mark.parametrize("objective", ["p90", "mean", "uncovered"])
def test_greedy_takes_the_best_candidate_is_reproducible_and_keeps_to_the_walls(objective) -> None:
    oob = ((20.0, 11.5, 30.0, 20.0),)
    b = _small(oob)
    rx = b.receiver_set(("phone",))
    cand = grid_candidates(b, 0, 3.0)
    f = b.floor(0)
    assert np.all(segment_distance_m(cand, f.segments_m) < 1e-9)
    assert not f.excluded(cand).any()
    p1 = greedy(b, 0, b.transmitters, rx, cand, 2, objective, 2.0)
    p2 = greedy(b, 0, b.transmitters, rx, cand, 2, objective, 2.0)
    assert p1.to_dict() == p2.to_dict()
    assert p1.curve[0] >= p1.curve[1] >= p1.curve[2]
    # the first choice is the brute-force best of adding each candidate alone
    from pocketnav.plan.bounds import floor_grid
    from pocketnav.plan.placement import new_transmitters

    xy = floor_grid(b, 0, 2.0).xy_walkable
    scores = []
    for j in range(len(cand)):
        t = point_terms(b, 0, xy, None, b.transmitters.plus(
            new_transmitters(b.transmitters, cand[j:j + 1], 0)), rx)
        scores.append(objective_of(t["info"][:, 0], t["heard"][:, 0], objective, 4.0))
    assert p1.chosen_index[0] == int(np.argmin(scores))  # ties: the first
    assert p1.curve[1] == pytest.approx(min(scores), rel=1e-9)


def test_candidate_file_errors_name_the_line(tmp_path) -> None:
    b = _small()
    good = tmp_path / "c.csv"
    good.write_text("x_m,y_m\n# a comment\n10.0,8.5\n20,11.5\n", encoding="utf-8")
    np.testing.assert_allclose(read_candidates(good, b, 0), [[10.0, 8.5], [20.0, 11.5]])
    bad = tmp_path / "bad.csv"
    bad.write_text("x_m,y_m\n10.0,8.5\n12.0;8.5\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"bad.csv:3: expected 'x_m,y_m'"):
        read_candidates(bad, b, 0)
    off_wall = tmp_path / "off.csv"
    off_wall.write_text("15.0,5.0\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"off.csv:1: candidate \(15, 5\) m is not on a wall"):
        read_candidates(off_wall, b, 0)
    bad.write_text("12.0;8.5\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"bad.csv:1: expected"):
        read_candidates(bad, b, 0)
    with pytest.raises(InputError, match=r"--add 3 is more than the 2 candidate"):
        greedy(b, 0, b.transmitters, b.receiver_set(("phone",)), read_candidates(good, b, 0), 3)


def test_transmitter_outside_and_no_walkable_area_are_errors(tmp_path) -> None:
    text = SMALL.read_text(encoding="utf-8").replace("x_m = 25.0", "x_m = 45.0")
    p = tmp_path / "out.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(InputError, match=r"office-ap-2.*15.0 m outside the building"):
        from_scenario(load_scenario(p))
    with pytest.raises(InputError, match="no walkable area"):
        _small(((-1.0, -1.0, 31.0, 21.0),))


def test_plan_command_writes_maps_and_keeps_a_users_folder(tmp_path, capsys) -> None:
    from pocketnav.cli import main

    out = tmp_path / "plan"
    args = ["plan", str(SMALL), "--out", str(out), "--resolution", "2", "--add", "1",
            "--spacing", "4", "--no-figures"]
    assert main(args) == 0
    doc = json.loads((out / "plan.json").read_text(encoding="utf-8"))
    assert doc["placement"]["objective"] == "mean" and len(doc["transmitters"]) == 5
    assert doc["inputs"]["sha256"] and doc["version"]
    with np.load(out / "maps_floor0.npz") as z:
        assert z["crlb_m"].shape[1:] == z["walkable"].shape
    first = (out / "plan.json").read_bytes()
    assert main(args) == 2 and "--force" in capsys.readouterr().err
    assert main(args + ["--force"]) == 0 and (out / "plan.json").read_bytes() == first
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("x", encoding="utf-8")
    assert main(["plan", str(SMALL), "--out", str(mine), "--force"]) == 2
    assert main(["plan", str(SMALL), "--out", str(tmp_path / "p2"), "--add", "2", "--candidates",
                 str(tmp_path / "missing.csv")]) == 2
