"""Diagnostics of a demo run: why the fused tracks are as good (or bad) as they are.

For each session of a ``pocketnav demo`` output folder: RMSE against the landmark reference of IMU,
WLS-phone, WLS-smart, the EKF-smart of the run (Q/R tuned on the calibration walk), its beyond-the-
paper variants (adaptive R from the WLS covariance; NIS gating at the chi2(2) 99 % point), and an
*oracle* EKF-smart whose Q/R are grid-searched on that very session. The oracle is a diagnostic
bound only (it peeks at the evaluation path); it is never used for any reported result.

Usage::

    .venv/bin/python scripts/fusion_diagnostics.py pocketnav-demo
"""

from __future__ import annotations

import itertools
import json
import sys
from pathlib import Path

import numpy as np

from pocketnav.fusion.config import EkfConfig
from pocketnav.fusion.methods import filter_track, imu_track, prepare_inputs
from pocketnav.model import load_model
from pocketnav.reference import reference_positions
from pocketnav.report import md_table
from pocketnav.session import read_session

ORACLE_GRID = {"r_xy_m2": (16, 64, 144, 576, 2304), "q_xy_m2ps": (0.0025, 0.01, 0.05, 0.2),
               "q_psi_rad2ps": (0.01, 0.2, 12.8), "r_psi_rad2": (0.00016, 0.0025, 0.04)}


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else "pocketnav-demo")
    res = json.loads((out / "results.json").read_text())
    model = load_model(out / "model.json")
    tuned = EkfConfig.from_dict(res["config"]["ekf"])
    rows = []
    for name in ["calibration"] + list(res["paths"]):
        s = read_session(out / "sessions" / name)
        inp = prepare_inputs(s, model)
        ref = reference_positions(s.landmarks, inp.t_s)
        ok = np.all(np.isfinite(ref), axis=1)

        def rmse(tr, ok=ok, ref=ref) -> float:
            d = tr.xy_m[ok] - ref[ok]
            return float(np.sqrt(np.nanmean(np.sum(d * d, axis=1))))

        best = (np.inf, None)
        keys = list(ORACLE_GRID)
        for vals in itertools.product(*ORACLE_GRID.values()):
            c = tuned.replace(**dict(zip(keys, vals, strict=True)))
            v = rmse(filter_track(inp, "ekf-smart", c)[0])
            if v < best[0]:
                best = (v, vals)
        rows.append([name, f"{rmse(imu_track(inp)):.2f}", f"{rmse(inp.fixes['wls-phone']):.2f}",
                     f"{rmse(inp.fixes['wls-smart']):.2f}",
                     f"{rmse(filter_track(inp, 'ekf-smart', tuned)[0]):.2f}",
                     f"{rmse(filter_track(inp, 'ekf-smart', tuned.replace(adaptive_r=True))[0]):.2f}",
                     f"{rmse(filter_track(inp, 'ekf-smart', tuned.replace(gate_chi2=9.21))[0]):.2f}",
                     f"{best[0]:.2f}", str(dict(zip(keys, best[1], strict=True)))])
    hdr = ["session", "IMU", "WLS-phone", "WLS-smart", "EKF-smart (tuned on calib.)",
           "+ adaptive R", "+ NIS gate", "oracle EKF-smart", "oracle Q/R"]
    print(f"RMSE (m) vs the landmark reference, demo output {out} (seed {res['seed']})\n")
    print(md_table(hdr, rows))
    ps = model.fit_stats.get("pathloss", {}) if hasattr(model, "fit_stats") else {}
    for dev, st in ps.items():
        r = st.get("ranging", {})
        print(f"\npath-loss {dev}: alpha {st.get('alpha'):.2f}, sigma {st.get('sigma_db'):.2f} dB; "
              f"ranging error median {r.get('median_m', float('nan')):.1f} m, RMSE "
              f"{r.get('rmse_m', float('nan')):.1f} m (calibration walk)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
