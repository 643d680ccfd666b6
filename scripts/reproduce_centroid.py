"""Does the WLS multilateration help over the ranges' weighted centroid on the replica?

For each evaluation path (default seed, model calibrated on the calibration walk only) and each WLS
method, compares per epoch with a fix: the WLS fix, the 1/d^2-weighted centroid of the anchors
heard in that epoch (d = the same estimated ranges), and the anchor with the shortest estimated
range; errors against the exact truth, printed as (median, RMSE) in m.

Usage: .venv/bin/python scripts/reproduce_centroid.py
"""

from __future__ import annotations

import warnings

import numpy as np

from pocketnav.calibration import calibrate
from pocketnav.reference import truth_positions
from pocketnav.rss.fixes import estimate_ranges, wls_result
from pocketnav.sim import REPLICA, load_scenario
from pocketnav.sim.engine import simulate_session


def _stats(e: list[float]) -> tuple[float, float]:
    a = np.asarray(e)
    return round(float(np.median(a)), 1), round(float(np.sqrt(np.mean(a**2))), 1)


def main() -> int:
    warnings.simplefilter("ignore")
    sc = load_scenario(REPLICA)
    model = calibrate([simulate_session(sc, "calibration", sc.seed)])
    for p in ("path1", "path2", "path3"):
        s = simulate_session(sc, p, sc.seed)
        for meth, ranging in (("wls-phone", "pathloss"), ("wls-smart", "gmm")):
            t, res, obs, _ = wls_result(s, model, meth)
            tr = truth_positions(s.truth, t)
            d, _ = estimate_ranges(obs, s.anchors, model.rss, ranging,
                                   phone_only=(meth == "wls-phone"))
            a_xy = s.anchors.xy_m[obs.anchor]
            e_wls, e_cen, e_near = [], [], []
            for k in range(len(t)):
                m = obs.epoch == k
                if not (np.isfinite(res.xy_m[k, 0]) and np.isfinite(tr[k, 0])):
                    continue
                w = 1.0 / np.maximum(d[m], 1.0) ** 2
                c = (a_xy[m] * w[:, None]).sum(axis=0) / w.sum()
                e_wls.append(float(np.hypot(*(res.xy_m[k] - tr[k]))))
                e_cen.append(float(np.hypot(*(c - tr[k]))))
                e_near.append(float(np.hypot(*(a_xy[m][np.argmin(d[m])] - tr[k]))))
            print(p, meth, "wls", _stats(e_wls), "weighted centroid", _stats(e_cen),
                  "nearest anchor", _stats(e_near))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
