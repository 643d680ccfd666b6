"""Benchmark: the map-aware particle filter, 1,000 particles on a 1-hour replica session.

Target (issue 19): <= 5 s after compilation (wall time, ``met``; the CPU time the run got,
``cpu_s``, and the machine's load are reported beside it: on a shared machine the wall time is
the CPU time times the contention). Baseline measured in the same run: the tightly-coupled EKF
(``run_ekf_tc``) on the same epochs and ranges.

The session: the replica's path 1 walked forth and back at 1.25 m/s for 3,600 one-second epochs in
the replica's walkable space (its plan), the PDR displacements with a 0.1 rad heading bias and 5 %
length noise, and every epoch a range to each of the replica's anchors within 35 m (2 m noise, 3 m
std given).

``bench_particle_smoother_1h`` (target: the filter's, <= 5 s after compilation for the hour): the
fixed-lag particle smoother (``pf-smart-pl-smooth``,
:func:`~pocketnav.fusion.particle.run_particle_smooth`, lag ``SMOOTH_LAG_EPOCHS``) on the same
session, the filter alone (``run_particle``) the baseline in the same run; its memory is the
bytes of the arrays its kernel holds (the ring of ``lag + 1`` epochs of particles, the outputs),
beside what keeping every epoch's particles (the whole lineage) would hold.
"""

from __future__ import annotations

import os
import time

import numpy as np

from pocketnav.demo import floor_of
from pocketnav.fusion._pf_kernels import N_OUT, N_SMOOTH
from pocketnav.fusion.config import TcEkfConfig
from pocketnav.fusion.ekf_tc import run_ekf_tc
from pocketnav.fusion.particle import (
    SMOOTH_LAG_EPOCHS,
    ParticleConfig,
    run_particle,
    run_particle_smooth,
)
from pocketnav.sim import REPLICA, load_scenario
from pocketnav.sim.geometry import build_path
from pocketnav.walkable import from_session_plan

from run import best_of

N_EPOCHS = 3600


def _session():
    sc = load_scenario(REPLICA)
    space = from_session_plan(floor_of(sc))
    g = build_path(sc.path("path1").xy_m, 0.9)
    s = np.arange(0.0, g.length_m, 1.25)
    s = np.concatenate([s, s[::-1]])
    s = np.resize(s, N_EPOCHS + 1)
    x, y, _ = g.at(s)
    truth = np.column_stack([x, y])
    rng = np.random.default_rng(19)
    d = np.diff(truth, axis=0) * (1 + 0.05 * rng.standard_normal((N_EPOCHS, 1)))
    c, sn = np.cos(0.1), np.sin(0.1)
    d = d @ np.array([[c, sn], [-sn, c]])
    anc = sc.anchor_xy_m
    off, axy, rr = [0], [], []
    for k in range(N_EPOCHS):
        dist = np.hypot(*(anc - truth[k + 1]).T)
        near = dist < 35.0
        axy.append(anc[near])
        rr.append(np.abs(dist[near] + 2.0 * rng.standard_normal(int(near.sum()))))
        off.append(off[-1] + int(near.sum()))
    return (space, truth, d, np.array(off, np.int64), np.vstack(axy), np.concatenate(rr))


def bench_particle_1h() -> dict:
    space, truth, d, off, axy, rr = _session()
    t = np.arange(1, N_EPOCHS + 1, dtype=float)
    sig = np.full(len(rr), 3.0)
    cfg = ParticleConfig(n_particles=1000, seed=1)

    def pf():
        return run_particle(space, truth[0, 0], truth[0, 1], 0.0, t, d, cfg, offsets=off,
                            anchors_m=axy, ranges_m=rr, range_sigma_m=sig)

    v = np.hypot(*d.T)
    h = np.arctan2(d[:, 1], d[:, 0])
    x0 = np.array([truth[0, 0], truth[0, 1], 0.0, h[0]])

    def ekf():
        return run_ekf_tc(x0, 0.0, t, v, h, off, axy, rr, sig, TcEkfConfig())

    t0 = time.perf_counter()
    run = pf()
    ekf()
    first = time.perf_counter() - t0
    ours = best_of(pf, repeat=2)
    base = best_of(ekf, repeat=2)
    c0 = time.process_time()
    pf()
    cpu = time.process_time() - c0  # the CPU the run got: on a shared machine far below its wall
    c0 = time.process_time()
    ekf()
    cpu_ekf = time.process_time() - c0
    err = np.hypot(*(run.xy_m - truth[1:]).T)
    return {"name": "particle filter, 1000 particles, 1-hour replica session", "ours_s": ours,
            "baseline": "tightly-coupled EKF (run_ekf_tc) on the same epochs and ranges",
            "baseline_s": base, "target": "<= 5 s after compilation", "met": ours <= 5.0,
            "first_call_s": first, "cpu_s": cpu, "baseline_cpu_s": cpu_ekf,
            "load_avg_1min": os.getloadavg()[0], "n_epochs": N_EPOCHS, "n_ranges": int(len(rr)),
            "pf_rmse_m": float(np.sqrt(np.mean(err ** 2))),
            "pf_wall_crossings": space.wall_crossings(run.xy_m)}


def smoother_bytes(n_particles: int, lag: int, n_epochs: int) -> int:
    """Bytes of the arrays :func:`pocketnav.fusion._pf_kernels.pf_smooth_run` holds: the ring of
    ``lag + 1`` epochs (x, y, bias, scale, weight, layer, parent and the carried-back weights,
    8 bytes each) and the two outputs."""
    return 8 * (8 * (lag + 1) * n_particles + n_epochs * (N_OUT + N_SMOOTH))


def bench_particle_smoother_1h() -> dict:
    space, truth, d, off, axy, rr = _session()
    t = np.arange(1, N_EPOCHS + 1, dtype=float)
    sig = np.full(len(rr), 3.0)
    cfg = ParticleConfig(n_particles=1000, seed=1)
    kw = {"offsets": off, "anchors_m": axy, "ranges_m": rr, "range_sigma_m": sig}

    def ps():
        return run_particle_smooth(space, truth[0, 0], truth[0, 1], 0.0, t, d, cfg, **kw)

    def pf():
        return run_particle(space, truth[0, 0], truth[0, 1], 0.0, t, d, cfg, **kw)

    t0 = time.perf_counter()
    sm = ps()
    first = time.perf_counter() - t0
    ours = best_of(ps, repeat=2)
    base = best_of(pf, repeat=2)
    c0 = time.process_time()
    ps()
    cpu = time.process_time() - c0
    c0 = time.process_time()
    pf()
    cpu_pf = time.process_time() - c0
    err_s = np.hypot(*(sm.xy_m - truth[1:]).T)
    err_f = np.hypot(*(sm.filtered.xy_m - truth[1:]).T)
    return {"name": "particle smoother (fixed lag), 1000 particles, 1-hour replica session",
            "ours_s": ours, "baseline": "the particle filter alone (run_particle), same session",
            "baseline_s": base, "target": "<= 5 s after compilation", "met": ours <= 5.0,
            "first_call_s": first, "cpu_s": cpu, "baseline_cpu_s": cpu_pf,
            "load_avg_1min": os.getloadavg()[0], "lag_epochs": SMOOTH_LAG_EPOCHS,
            "memory_bytes": smoother_bytes(1000, SMOOTH_LAG_EPOCHS, N_EPOCHS),
            "memory_bytes_whole_lineage": smoother_bytes(1000, N_EPOCHS, N_EPOCHS),
            "smoother_rmse_m": float(np.sqrt(np.mean(err_s ** 2))),
            "filter_rmse_m": float(np.sqrt(np.mean(err_f ** 2))),
            "smoother_wall_crossings": space.wall_crossings(sm.xy_m)}


BENCHMARKS = [bench_particle_1h, bench_particle_smoother_1h]
