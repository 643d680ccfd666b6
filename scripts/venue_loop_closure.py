"""Within-walk radio loop closures for the venue dead reckoning (issue 12): a lever measured, not
built.

Every IPIN 2023 route goes out and comes back: about a third of each walk's landmarks lie within
3 m of one pressed more than 60 s earlier in the same walk. Where the walker passes a place again,
the phone should hear about what it heard there before, so the current RSS vector matched against
the walk's own earlier vectors would say "you are where you were at time t_i" without any map of
the building, which is what the survey's fingerprint map cannot say on a route it did not cover.

For every route a venue is learnt from the other routes (the error budget's fixed settings:
``scripts/venue_error_budget.py``, the gyro heading at 0.5 deg/s, no radio, no corridors), and each
walk of the route is tracked with ``pdr-hde`` plus **self-fixes**: at each 1 s epoch ``j`` (the
WiFi vector of its window) the earlier epoch ``i`` of the same walk and barometric floor, at least
``MIN_DT_S`` before and ``MIN_PATH_M`` of dead-reckoned path back, whose vector is nearest (the RMS
dB difference over the transmitters heard in either; WiFi of a ``--window`` s window, and BLE of
``--ble`` s with it, -100 dBm for one not heard; with ``--seq L``
the mean over ``L`` consecutive epochs, the earlier run read forward or backward, for a walk back
the other way) gives a position fix at the track's own estimate at ``t_i`` with sigma ``--sigma``,
when that distance is below ``--tau`` dB and below ``--rho`` times the median over the candidates
(the EKF's chi-square gate applies as to any fix). A fix's position is the estimate at an earlier
time, so the track is run to its fixed point (each run's estimates at the ``t_i`` feed the next
run's fixes until none moves): the sequential, causal track, since a fix at ``t_j`` reads only
estimates before ``t_j - MIN_DT_S``.

``--oracle`` takes each epoch's partner from the walk's own landmark reference instead (the earlier
epoch nearest in place, if within ``--tau`` m): what loop closure could give with a perfect
matcher (it reads the scored walk's landmarks: a measurement, never a method).

    OMP_NUM_THREADS=1 .venv/bin/python scripts/venue_loop_closure.py --tau 5 6 7 --rho 0.6 1 \
        --sigma 1.5 3 [--seq 3] [--window 4] [--ble 4] [--oracle]

prints the pooled competition p75 (and per route) of every setting, beside ``pdr-hde`` without, and
how far apart the matched epochs are on the walk's landmark reference (a diagnostic).
"""

from __future__ import annotations

import argparse
import itertools
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.datasets import ipin2023
from pocketnav.fusion.venue_ekf import VenueEkfParams
from pocketnav.metrics import competition_score
from pocketnav.reference import step_reference_positions
from pocketnav.venue.build import score_walk, venue_from, with_heading_noise
from pocketnav.venue.model import Venue
from pocketnav.venue.track import _events, baro_floors, filter_events, start_of, track_events
from pocketnav.venue.walk import Walk

sys.path.insert(0, str(Path(__file__).resolve().parent))
from venue_error_budget import by_route, training_walks  # noqa: E402

MIN_DT_S = 30.0
MIN_PATH_M = 20.0
MAX_RUNS = 40


def _distances(F: np.ndarray, H: np.ndarray, c: np.ndarray, j: int, seq: int) -> np.ndarray:
    """RMS dB distance of epoch ``j`` (with ``seq > 1``: of the ``seq`` epochs ending at it) to
    each candidate ``c`` (inf where a run does not fit before ``j``'s own)."""
    def rms(a: np.ndarray, b: int) -> np.ndarray:
        u = H[a] | H[b]
        return np.sqrt(((F[a] - F[b]) ** 2 * u).sum(1) / np.maximum(u.sum(1), 1))
    if seq <= 1:
        return rms(c, j)
    if j < seq - 1:
        return np.full(len(c), np.inf)
    fwd, bwd = np.zeros(len(c)), np.zeros(len(c))
    last = len(F) - 1
    for q in range(seq):
        b = j - seq + 1 + q
        fwd += rms(np.clip(c - (seq - 1) + q, 0, last), b)
        bwd += rms(np.clip(c + (seq - 1) - q, 0, last), b)
    fits = (c >= seq - 1) & (c + seq - 1 < j - seq)
    return np.where(fits, np.minimum(fwd, bwd) / seq, np.inf)


def pairs(walk: Walk, venue: Venue, tau: float, rho: float, seq: int,
          windows_s: dict[str, float], oracle: bool) -> tuple[np.ndarray, np.ndarray]:
    """Epoch times ``t_j`` with a self-fix and the earlier times ``t_i`` they read (module
    docstring)."""
    t0, _, _ = start_of(walk)
    v = walk.vectors(windows_s)
    ok = v.heard & (v.t_s > t0)
    t, R = v.t_s[ok], v.rss_dbm[ok]
    H = np.isfinite(R)
    F = np.where(H, R, -100.0)
    fl = baro_floors(walk, venue, t)
    ts, length, _ = walk.steps_with(*venue.pdr_for(walk.device), venue.stair_factor,
                                    venue.heading_tau_s, venue.heading_gyro_dps)
    after = walk.steps_t_s > t0
    cum = np.concatenate([[0.0], np.cumsum(length[after])])
    s = cum[np.searchsorted(ts[after], t, side="right")]  # dead-reckoned path, causal
    lm = walk.landmarks
    ref = step_reference_positions(lm, walk.steps_t_s, t) if oracle and lm is not None else None
    tj, ti = [], []
    for j in range(len(t)):
        c = np.flatnonzero((t < t[j] - MIN_DT_S) & (s < s[j] - MIN_PATH_M) & (fl == fl[j]))
        if not len(c):
            continue
        if ref is not None:
            if lm is None or t[j] > lm.t_s[-1]:
                continue
            d = np.hypot(*(ref[c] - ref[j]).T)
            k = int(np.argmin(d))
            if d[k] < tau:
                tj.append(t[j])
                ti.append(t[c[k]])
            continue
        d = _distances(F, H, c, j, seq)
        fin = np.isfinite(d)
        if not fin.any():
            continue
        k = int(np.argmin(d))
        if d[k] < tau and d[k] < rho * np.median(d[fin]):
            tj.append(t[j])
            ti.append(t[c[k]])
    return np.array(tj), np.array(ti)


def self_fixed(walk: Walk, venue: Venue, tj: np.ndarray, ti: np.ndarray, sigma_m: float
               ) -> dict[str, Any]:
    """``pdr-hde`` with the self-fixes at ``tj`` reading the track at ``ti``, at its fixed point."""
    t0, p0, _ = start_of(walk)
    none = _events(walk, venue, t0, np.zeros(0), np.zeros((0, 2)))
    out = filter_events(venue, t0, p0, none, baro_floors(walk, venue, np.concatenate([[t0], none[0]])),
                        venue.params)
    if not len(tj):
        return out
    prm = replace(venue.params, fix_sigma_m=sigma_m)
    z = np.full((len(tj), 2), np.nan)
    for _ in range(MAX_RUNS):
        new = out["xy_m"][np.searchsorted(out["t_s"], ti, side="right") - 1]
        if np.array_equal(new, z):
            return out
        z = new
        ev = _events(walk, venue, t0, tj, z)
        out = filter_events(venue, t0, p0, ev, baro_floors(walk, venue, np.concatenate([[t0], ev[0]])),
                            prm)
    raise RuntimeError(f"{walk.name}: the self-fixes did not settle in {MAX_RUNS} runs")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    ap.add_argument("--tau", type=float, nargs="+", default=[6.0])
    ap.add_argument("--rho", type=float, nargs="+", default=[0.6])
    ap.add_argument("--sigma", type=float, nargs="+", default=[1.5])
    ap.add_argument("--seq", type=int, default=1)
    ap.add_argument("--window", type=float, default=4.0, help="WiFi window, s")
    ap.add_argument("--ble", type=float, default=0.0, help="BLE window, s (0: WiFi alone)")
    ap.add_argument("--oracle", action="store_true")
    a = ap.parse_args(argv)
    walks = training_walks(a.data)
    frame = ipin2023.site_frame(a.data)
    params = replace(with_heading_noise(VenueEkfParams(), (0.5, 5.0)), fix_sigma_m=float("inf"),
                     hde_gate_rad=float(np.radians(35.0)))
    by = by_route(walks)
    venues = {r: venue_from([w for n, w in walks.items() if n not in names], {"wifi": 4.0}, 4,
                            params, frame, heading_gyro_dps=0.5) for r, names in sorted(by.items())}
    base = [score_walk(walks[n], track_events(walks[n], venues[r], "pdr-hde", maps={}))
            for r, names in sorted(by.items()) for n in names]
    print(f"pdr-hde without self-fixes: p75 {competition_score(base)['p75_m']:.3f} m", flush=True)
    windows = ({"ble": a.ble} if a.ble > 0 else {}) | {"wifi": a.window}
    for tau, rho, sig in itertools.product(a.tau, a.rho, a.sigma):
        per: dict[str, list[Any]] = {}
        n_fix = 0
        off: list[float] = []  # how far apart the matched epochs are on the landmark reference
        for r, names in sorted(by.items()):
            for n in names:
                tj, ti = pairs(walks[n], venues[r], tau, rho, a.seq, windows, a.oracle)
                n_fix += len(tj)
                lm = walks[n].landmarks
                if lm is not None and len(tj):
                    inside = (ti >= lm.t_s[0]) & (tj <= lm.t_s[-1])
                    a_, b_ = (step_reference_positions(lm, walks[n].steps_t_s, x[inside])
                              for x in (tj, ti))
                    off += np.hypot(*(a_ - b_).T).tolist()
                per.setdefault(r, []).append(score_walk(walks[n], self_fixed(walks[n], venues[r],
                                                                             tj, ti, sig)))
        pooled = competition_score([e for v in per.values() for e in v])["p75_m"]
        routes = " ".join(f"{r} {competition_score(v)['p75_m']:.2f}" for r, v in per.items())
        print(f"{'oracle ' if a.oracle else ''}tau {tau:g} rho {rho:g} sigma {sig:g} seq {a.seq}: "
              f"p75 {pooled:.3f} m, {n_fix} self-fixes (their partners "
              f"{np.median(off) if off else np.nan:.2f} m apart at the median, p75 "
              f"{np.percentile(off, 75) if off else np.nan:.2f} m) | {routes}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
