"""Planner: an accuracy map of a 6,000 m2 floor (the replica) at 0.5 m for 20 transmitters, and
one greedy placement step over 500 wall candidates (issue 17's speed targets), on one core.

Baselines (same run): for the map, the simulator's numpy wall-crossing test
(:func:`pocketnav.sim.geometry.wall_loss_db`, in chunks) on the same cell-transmitter pairs, the
part of the map the compiled kernel replaces; for the greedy step, recomputing the whole map with
each candidate added (:func:`pocketnav.plan.bounds.point_terms`), timed on 10 candidates and
scaled to 500.
"""

from __future__ import annotations

import time

import numpy as np

from pocketnav.plan.bounds import floor_grid, floor_maps, point_terms, trace_bound
from pocketnav.plan.building import from_scenario
from pocketnav.plan.placement import greedy, grid_candidates, new_transmitters
from pocketnav.sim import REPLICA, load_scenario
from pocketnav.sim.geometry import wall_loss_db

from run import best_of


def cpu_s(fn) -> float:
    """CPU time of one call, s (on a shared machine the wall time also counts the other jobs)."""
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def _replica_20():
    b = from_scenario(load_scenario(REPLICA))
    extra = new_transmitters(b.transmitters, np.array([[5.0, 5.0], [95.0, 55.0], [70.0, 50.0],
                                                       [95.0, 40.0], [40.0, 55.0], [5.0, 20.0]]), 0)
    return b, b.transmitters.plus(extra)


def bench_map() -> dict:
    b, tx = _replica_20()
    rx = b.receiver_set(("phone",))
    floor_maps(b, 0, tx, rx, 4.0)  # compile
    ours = best_of(lambda: floor_maps(b, 0, tx, rx, 0.5), repeat=3)
    cpu = cpu_s(lambda: floor_maps(b, 0, tx, rx, 0.5))
    rx2 = b.receiver_set(("phone", "watch"))
    both = best_of(lambda: floor_maps(b, 0, tx, rx2, 0.5), repeat=2)
    xy = floor_grid(b, 0, 0.5).xy_walkable
    f = b.floor(0)

    def numpy_walls() -> None:
        for i in range(0, len(xy), 2000):
            p = xy[i:i + 2000]
            wall_loss_db(np.repeat(p, len(tx), axis=0), np.tile(tx.xy_m, (len(p), 1)),
                         f.segments_m, f.segment_loss_db)

    base = best_of(numpy_walls, repeat=1)
    return {"name": "plan.map_6000m2_0.5m_20tx", "ours_s": ours,
            "baseline": "the simulator's numpy wall-crossing test alone on the same pairs",
            "baseline_s": base, "target": "<= 2 s (phone)", "met": ours <= 2.0,
            "phone_watch_s": both, "cells": int(len(xy)), "transmitters": len(tx), "cpu_s": cpu}


def bench_greedy_step() -> dict:
    b, tx = _replica_20()
    rx = b.receiver_set(("phone",))
    cand = grid_candidates(b, 0, 2.0)[:500]
    greedy(b, 0, tx, rx, cand[:3], 1, "p90", 4.0)  # compile
    ours = best_of(lambda: greedy(b, 0, tx, rx, cand, 1, "p90", 1.0), repeat=2)
    cpu = cpu_s(lambda: greedy(b, 0, tx, rx, cand, 1, "p90", 1.0))
    xy = floor_grid(b, 0, 1.0).xy_walkable

    def brute() -> None:
        for j in range(10):
            t = point_terms(b, 0, xy, None, tx.plus(new_transmitters(tx, cand[j:j + 1], 0)), rx)
            np.percentile(trace_bound(t["info"][:, 0]), 90)

    base = best_of(brute, repeat=1) * 50.0
    return {"name": "plan.greedy_step_500_candidates_1m", "ours_s": ours,
            "baseline": "recomputing the map per candidate (10 timed, x 50)", "baseline_s": base,
            "target": "<= 5 s", "met": ours <= 5.0, "candidates": int(len(cand)), "cpu_s": cpu}


def bench_greedy_step_walks() -> dict:
    """The same step with the objective along the replica's four walks (``over="walks"``: each
    epoch at its walk's heading instead of every cell at 8 headings), against the floor's step."""
    b, tx = _replica_20()
    rx = b.receiver_set(("phone",))
    cand = grid_candidates(b, 0, 2.0)[:500]
    greedy(b, 0, tx, rx, cand[:3], 1, "p90", 4.0, over="walks")  # compile
    ours = best_of(lambda: greedy(b, 0, tx, rx, cand, 1, "p90", 1.0, over="walks"), repeat=2)
    cpu = cpu_s(lambda: greedy(b, 0, tx, rx, cand, 1, "p90", 1.0, over="walks"))
    base = best_of(lambda: greedy(b, 0, tx, rx, cand, 1, "p90", 1.0), repeat=1)
    return {"name": "plan.greedy_step_500_candidates_walks", "ours_s": ours,
            "baseline": "the same step over the floor's 6,000 cells x 8 headings",
            "baseline_s": base, "target": "<= 5 s", "met": ours <= 5.0,
            "points": int(sum(len(w.xy_m) for w in b.walks)), "cpu_s": cpu}


BENCHMARKS = [bench_map, bench_greedy_step, bench_greedy_step_walks]
