"""The steps of a standing walker that the walking-bout rule keeps (issue 12): can a causal feature
tell them from walking steps? A lever measured, not built.

Each IPIN 2023 walk stops for 30-40 s at one mark (the mark pressed twice, 0 m apart). The
walking-bout rule (:func:`pocketnav.imu.handheld.walking_bouts`) keeps a step only in a run of
three, and so keeps the stop steps that come in runs (the walker turning on the spot, or shifting).
For every kept step between two presses this script labels it **stop** (presses < 0.5 m apart) or
**walk** (>= 3 m apart) and computes, over the 3 s before it (causal):

``period``    the acceleration norm's (the detector's low-passed norm) autocorrelation peak at
              lags of 0.3-1 s (a gait is periodic)
``norm_sd``   that norm's standard deviation, m/s^2
``gyro``      the mean gyro norm, rad/s
``gyro_v``    the mean |rate about gravity|, rad/s (turning on the spot)
``iv_cv``     the coefficient of variation of the last 4 step intervals
``weinberg``  the step's Weinberg factor

and prints each feature's percentiles for both classes, then how many of each a two-feature rule
(``iv_cv`` and ``gyro_v`` above thresholds) would drop.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/venue_stop_steps.py [--data ../shared/data/ipin2023]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pocketnav.datasets import ipin2023
from pocketnav.imu.handheld import gravity_direction, handheld_steps, walking_bouts
from pocketnav.venue import prepare

sys.path.insert(0, str(Path(__file__).resolve().parent))
from venue_error_budget import ROUTE_RE  # noqa: E402

FEATURES = ("period", "norm_sd", "gyro", "gyro_v", "iv_cv", "weinberg")
WINDOW_S = 3.0


def walk_rows(session: object) -> list[tuple[int, ...]]:
    """(label, features...) of the kept steps between presses of one session."""
    w = prepare(session)  # type: ignore[arg-type]
    imu, lm = w.session.imu, w.landmarks
    if imu is None or imu.gyr_b_radps is None or lm is None:
        return []
    st = handheld_steps(imu)
    t = st["t_s"]
    keep, _ = walking_bouts(t)
    tg, lp = st["grid_t_s"], st["norm_lp_mps2"]
    fs = 1.0 / (tg[1] - tg[0])
    gyro = np.linalg.norm(imu.gyr_b_radps, axis=1)
    gyro_v = np.abs(np.einsum("ij,ij->i", imu.gyr_b_radps, gravity_direction(imu)))
    label = np.full(len(t), -1)
    for k in range(len(lm) - 1):
        d = np.hypot(lm.x_m[k + 1] - lm.x_m[k], lm.y_m[k + 1] - lm.y_m[k])
        inside = (t > lm.t_s[k]) & (t <= lm.t_s[k + 1])
        label[inside] = 1 if d < 0.5 else (0 if d >= 3.0 else -1)
    lo, hi = int(0.3 * fs), int(1.0 * fs)
    rows = []
    for j in np.flatnonzero(keep & (label >= 0)):
        g = (tg > t[j] - WINDOW_S) & (tg <= t[j])
        x = lp[g] - lp[g].mean()
        ac = np.correlate(x, x, "full")[len(x) - 1:] / max(float(x @ x), 1e-12)
        s = (imu.t_s > t[j] - WINDOW_S) & (imu.t_s <= t[j])
        iv = np.diff(t[max(0, j - 4):j + 1])
        rows.append((int(label[j]), ac[lo:hi].max() if len(ac) > hi else np.nan, lp[g].std(),
                     gyro[s].mean(), gyro_v[s].mean(),
                     iv.std() / iv.mean() if len(iv) > 1 else np.nan, st["weinberg"][j]))
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    a = ap.parse_args(argv)
    rows = [r for i in ipin2023.discover(a.data) if ROUTE_RE.search(i.trial_id)
            for r in walk_rows(ipin2023.load(i))]
    arr = np.array(rows, float)
    lab, X = arr[:, 0], arr[:, 1:]
    stop, walk = lab == 1, lab == 0
    print(f"kept steps: {stop.sum()} in stops, {walk.sum()} walking")
    for k, name in enumerate(FEATURES):
        s, w = X[stop, k], X[walk, k]
        print(f"{name:9s} stop p10/50/90 {np.round(np.nanpercentile(s, [10, 50, 90]), 3)}   "
              f"walk p5/10/50/90/95 {np.round(np.nanpercentile(w, [5, 10, 50, 90, 95]), 3)}")
    print("rule iv_cv > A and gyro_v > B: stop steps dropped / walking steps dropped")
    for A in (0.1, 0.15, 0.2, 0.3):
        for B in (0.2, 0.3, 0.5):
            m = (X[:, 4] > A) & (X[:, 3] > B)
            print(f"  A {A:.2f} B {B:.1f}: {int((m & stop).sum())} / {int((m & walk).sum())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
