"""Placement along the walks and the exchange refinement (docs/planner.md, "Placement"), and the
posterior bound's cross-track PDR term."""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest

from pocketnav.errors import InputError
from pocketnav.plan.bounds import point_terms, posterior_bound
from pocketnav.plan.building import PdrNoise, from_scenario
from pocketnav.plan.placement import greedy, grid_candidates, new_transmitters, objective_of
from pocketnav.sim import REPLICA, load_scenario

SMALL = REPLICA.parent / "small-office.toml"


@pytest.fixture(scope="module")
def office():
    b = from_scenario(load_scenario(SMALL))
    return b, b.receiver_set(("phone",)), grid_candidates(b, 0, 5.0)


def _walk_objective(b, rx, xy_new, objective):
    """The objective along the office's walks, from scratch, with transmitters at ``xy_new``."""
    xy = np.vstack([w.xy_m for w in b.walks])
    hd = np.concatenate([w.heading_rad for w in b.walks])
    tx = b.transmitters.plus(new_transmitters(b.transmitters, np.asarray(xy_new), 0))
    t = point_terms(b, 0, xy, hd, tx, rx)
    return objective_of(t["info"][:, 0], t["heard"][:, 0], objective, 1.0)


def test_greedy_along_the_walks_takes_the_best_candidate_for_the_walks(office) -> None:
    b, rx, cand = office
    pl = greedy(b, 0, b.transmitters, rx, cand, 1, "mean", over="walks")
    brute = [_walk_objective(b, rx, cand[j:j + 1], "mean") for j in range(len(cand))]
    assert pl.chosen_index == [int(np.argmin(brute))]
    assert pl.curve[1] == pytest.approx(min(brute), rel=1e-9)
    assert pl.curve[0] == pytest.approx(_walk_objective(b, rx, np.zeros((0, 2)), "mean"), rel=1e-9)
    assert pl.to_dict()["over"] == "walks"
    with pytest.raises(InputError, match="no walk to place along"):
        greedy(dataclasses.replace(b, walks=()), 0, b.transmitters, rx, cand, 1, over="walks")
    with pytest.raises(InputError, match="--over must be one of"):
        greedy(b, 0, b.transmitters, rx, cand, 1, over="corridors")


def test_exchange_ends_at_a_swap_optimum_no_worse_than_greedy(office) -> None:
    b, rx, cand = office
    g = greedy(b, 0, b.transmitters, rx, cand, 2, "p90", over="walks")
    e = greedy(b, 0, b.transmitters, rx, cand, 2, "p90", over="walks", exchange=True)
    assert e.to_dict() == greedy(b, 0, b.transmitters, rx, cand, 2, "p90", over="walks",
                                 exchange=True).to_dict()
    assert e.curve == g.curve  # the greedy's curve is kept
    ex = e.exchange
    assert ex is not None and ex["objective_greedy"] == pytest.approx(g.curve[-1], abs=1e-4)
    final = _walk_objective(b, rx, e.chosen_xy_m, "p90")
    assert ex["objective"] == pytest.approx(final, abs=1e-4) and final <= g.curve[-1] + 1e-9
    assert len(set(e.chosen_index)) == 2
    # no single swap of a chosen transmitter for a free candidate lowers the objective
    for i, j in itertools.product(range(2), range(len(cand))):
        if j in e.chosen_index:
            continue
        trial = list(e.chosen_index)
        trial[i] = j
        assert _walk_objective(b, rx, cand[trial], "p90") >= final - 1e-9


def test_plan_command_places_along_the_walks_with_the_exchange(tmp_path) -> None:
    from pocketnav.cli import main

    out = tmp_path / "plan"
    assert main(["plan", str(SMALL), "--out", str(out), "--resolution", "2", "--add", "2",
                 "--spacing", "5", "--objective", "p90", "--over", "walks", "--exchange",
                 "--no-figures"]) == 0
    doc = json.loads((out / "plan.json").read_text(encoding="utf-8"))
    assert doc["config"]["over"] == "walks" and doc["config"]["exchange"] is True
    pl = doc["placement"]
    assert pl["over"] == "walks" and pl["exchange"]["objective"] <= pl["objective_curve"][-1]
    assert main(["plan", str(SMALL), "--out", str(tmp_path / "p2"), "--add", "1",
                 "--over", "rooms"]) == 2


def test_cross_track_pdr_noise_grows_the_bound_across_the_walk_only() -> None:
    n, c = 6, 0.3
    xy = np.column_stack([np.arange(n, dtype=float), np.zeros(n)])  # east at 1 m per epoch
    pdr = PdrNoise(0.0, 0.0, 1e-9, 0.0, 1.0, 1e-9, cross_m=c)
    got = posterior_bound(xy, np.zeros(n), np.zeros((n, 3)), pdr)
    k = np.arange(n)
    np.testing.assert_allclose(got, np.sqrt(2.0 + k * c ** 2), rtol=1e-6)
    north = posterior_bound(xy[:, ::-1], np.full(n, np.pi / 2), np.zeros((n, 3)), pdr)
    np.testing.assert_allclose(north, got, rtol=1e-6)  # the same across a northward walk
    # radio that pins y every epoch absorbs an eastward walk's cross-track error, not along-track
    pinned = posterior_bound(xy, np.zeros(n), np.tile([0.0, 0.0, 1e8], (n, 1)), pdr)
    np.testing.assert_allclose(pinned, 1.0, rtol=1e-4)
    along = posterior_bound(xy, np.zeros(n), np.tile([0.0, 0.0, 1e8], (n, 1)),
                            PdrNoise(c, 0.0, 1e-9, 0.0, 1.0, 1e-9))
    np.testing.assert_allclose(along, np.sqrt(1.0 + k * c ** 2), rtol=1e-4)


def test_maps_and_placement_are_per_floor_on_a_two_floor_venue_like_building() -> None:
    from pocketnav.plan.bounds import floor_maps
    from pocketnav.plan.building import Building, FloorPlan, Receiver, Transmitters

    rx = (Receiver("phone", 0.0, -95.0, 0.0, 0.0, 0.0, 0.0),)
    xy = np.array([[0.0, 0.0], [40.0, 0.0], [20.0, 15.0], [0.0, 0.0], [40.0, 0.0], [20.0, 15.0]])
    lv = np.array([0, 0, 0, 1, 1, 1])
    tx = Transmitters(tuple(f"T{i}" for i in range(6)), lv, xy, np.full(6, -40.0), np.full(6, 2.5),
                      np.full(6, 4.0), np.zeros(6))
    floors = tuple(FloorPlan(k, (-5.0, -5.0, 45.0, 20.0), None, np.zeros((0, 4)), np.zeros(0),
                             np.array([[0.0, 5.0, 40.0, 5.0]])) for k in (0, 1))
    b = Building("two", "venue", "two.json", "", floors, tx, rx, 1.0, 0.5, 1.0, 4.0, (),
                 PdrNoise(0.05, 0.01, 1e-3, 1e-5, 1.0, 0.05), 1.2)
    cand = grid_candidates(b, 1, 4.0)
    pl = greedy(b, 1, tx, rx, cand, 2, "p90", 1.0, exchange=True)
    assert set(pl.added.floor.tolist()) == {1}
    before = [floor_maps(b, k, tx, rx, 1.0) for k in (0, 1)]
    after = [floor_maps(b, k, tx.plus(pl.added), rx, 1.0) for k in (0, 1)]
    np.testing.assert_array_equal(after[0].crlb_m, before[0].crlb_m)  # the other floor: unchanged
    p90 = [float(np.nanpercentile(m.crlb_m[0], 90)) for m in (before[1], after[1])]
    assert p90[1] < p90[0] and p90[1] == pytest.approx(pl.exchange["objective"], abs=1e-3)
