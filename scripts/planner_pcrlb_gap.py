"""Why the tightly-coupled filter is above its posterior bound on the replica: the gap measured and
attributed (docs/planner.md, "The gap to the posterior bound, attributed").

For each variant of the replica (as built; the body loss off; the wall losses off; both off),
simulated with the scenario's seed, calibrated and tuned on its calibration walk as
``scripts/planner_check.py`` does, and for each evaluation path and each of ``ekf-phone-tc`` (its
bound: the phone) and ``ekf-smart-pl-tc`` (the best causal method; phone + watch):

- **RMSE** of the filter against the truth, every epoch;
- **the PDR's measured errors**: the IMU block's per-epoch speed and heading (the filter's PDR
  input) against the truth, pooled over the variant's four walks: the along-track error std per
  epoch, the heading error's prior (its RMS over the first moving epochs of each walk) and its
  white part and random walk (a fit of the variogram ``E(e[k+L] - e[k])^2 = 2 s_w^2 + L s_rw^2``,
  L = 1..20); the white part becomes a cross-track error ``speed x s_w`` per epoch;
- **bounds**: the planner's (the simulator's input noise: step model and gyro), the same recursion
  with the measured PDR errors, and that with the correlated-shadowing inflation;
- **the filter's own std** (RMS of ``sqrt(tr P)`` of its covariance);
- **oracle tuning**: the tightly-coupled grid (``tuning.TC_GRID``) tuned on the evaluation path
  itself against its truth, the best the grid allows;
- **measured noise values**: the filter run with its PDR noise set to the measured values
  (``r_v``, ``r_psi``, ``p0_bias``, ``q_bias``) and ``range_k`` set so that the range variance is
  the measured one (RMS of the range error / the model's std).

Usage: OMP_NUM_THREADS=1 python scripts/planner_pcrlb_gap.py --out planner-pcrlb-gap.json
       (``--variants none no-body`` for a subset; about 8 minutes per variant, unloaded)
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from planner_check import errors, load_variant, rms, truth_walk  # noqa: E402

from pocketnav import __version__  # noqa: E402
from pocketnav.fusion.methods import TABLE, filter_track, prepare_inputs, run_methods  # noqa: E402
from pocketnav.pipeline import calibrate_and_tune  # noqa: E402
from pocketnav.plan.bounds import point_terms, posterior_bound, shadow_inflation  # noqa: E402
from pocketnav.plan.building import PdrNoise, from_scenario  # noqa: E402
from pocketnav.sim import REPLICA, simulate_session  # noqa: E402
from pocketnav.tuning import tune_filter  # noqa: E402

METHODS = {"ekf-phone-tc": ("phone",), "ekf-smart-pl-tc": ("phone", "watch")}
MOVING_MPS = 0.3
PRIOR_EPOCHS = 10
LAGS = np.arange(1, 21)


def pdr_errors(session: Any, inp: Any) -> dict[str, np.ndarray]:
    """Per epoch: the PDR's speed error (m/s), heading error (rad), the truth speed."""
    xy, h = truth_walk(session, inp.t_s)
    v = np.r_[np.nan, np.hypot(*np.diff(xy, axis=0).T) / np.diff(inp.t_s)]
    ev = inp.v_mps - v
    eh = np.angle(np.exp(1j * (inp.heading_rad - h)))
    return {"ev": ev, "eh": eh, "v": v}


def pdr_stats(walks: list[dict[str, np.ndarray]], speed_mps: float) -> dict[str, float]:
    """The measured PDR error statistics (module docstring), pooled over ``walks``."""
    ev = np.concatenate([w["ev"][np.isfinite(w["ev"])] for w in walks])
    priors, gam = [], np.zeros(len(LAGS))
    cnt = np.zeros(len(LAGS))
    acf1 = []
    for w in walks:
        mv = np.isfinite(w["eh"]) & (np.nan_to_num(w["v"]) > MOVING_MPS)
        e = np.unwrap(w["eh"][mv])
        priors.extend(e[:PRIOR_EPOCHS].tolist())
        for i, lag in enumerate(LAGS):
            d = e[lag:] - e[:-lag]
            gam[i] += np.sum(d ** 2)
            cnt[i] += len(d)
        a = w["ev"][np.isfinite(w["ev"])]
        a = a - a.mean()
        acf1.append(float(np.corrcoef(a[:-1], a[1:])[0, 1]))
    gam /= cnt
    # least squares of gam = c0 + c1 L with c0 = 2 s_w^2, c1 = s_rw^2, both kept non-negative
    c1, c0 = np.polyfit(LAGS, gam, 1)
    c0, c1 = max(float(c0), 0.0), max(float(c1), 0.0)
    s_w = float(np.sqrt(c0 / 2.0))
    return {"speed_err_mean_mps": float(np.mean(ev)), "along_m": float(np.std(ev)),
            "speed_err_acf1": float(np.mean(acf1)),
            "heading_prior_rad": float(np.sqrt(np.mean(np.square(priors)))),
            "heading_white_rad": s_w, "heading_rw_rad": float(np.sqrt(c1)),
            "cross_m": speed_mps * s_w, "variogram_rad2": [round(float(g), 6) for g in gam]}


def measured_pdr(nominal: PdrNoise, st: dict[str, float]) -> PdrNoise:
    return PdrNoise(along_m=st["along_m"], heading_rw_rad=st["heading_rw_rad"],
                    gyro_bias_radps=nominal.gyro_bias_radps, bias_rw_radps=nominal.bias_rw_radps,
                    p0_xy_m=nominal.p0_xy_m, p0_heading_rad=st["heading_prior_rad"],
                    cross_m=st["cross_m"])


def range_k_measured(session: Any, inp: Any, wls: str) -> float:
    """The ``range_k`` at which ``(k sigma_i)^2`` is the measured range error variance."""
    r = inp.ranges[wls]
    xy, _ = truth_walk(session, r.t_s)
    k = np.repeat(np.arange(len(r.t_s)), np.diff(r.offsets))
    d_true = np.hypot(xy[k, 0] - r.anchor_xy_m[:, 0], xy[k, 1] - r.anchor_xy_m[:, 1])
    z = (r.d_m - d_true) / r.sigma_m
    z = z[np.isfinite(z)]
    return float(np.sqrt(np.mean(z ** 2)))


def variant_run(variant: str) -> dict[str, Any]:
    scen = load_variant(REPLICA, variant)
    seed = int(scen.seed)
    b = from_scenario(scen)
    sessions = {n: simulate_session(scen, n, seed) for n in scen.path_names}
    model, _ = calibrate_and_tune([sessions["calibration"]])
    cfg = model.fusion.ekf_tc
    infl = shadow_inflation(b, b.speed_mps)
    runs = {}
    for n, s in sessions.items():
        names = list(METHODS) if n != "calibration" else ["imu"]
        runs[n] = (s, run_methods(s, model, names + ["imu"], model.fusion)
                   if n != "calibration" else None,
                   prepare_inputs(s, model, ["imu"]) if n == "calibration" else None)
    walks = [pdr_errors(s, r.inputs if r is not None else ci) for s, r, ci in runs.values()]
    st = pdr_stats(walks, b.speed_mps)
    pdr_m = measured_pdr(b.pdr, st)
    out: dict[str, Any] = {"variant": variant, "seed": seed, "scenario_sha256": scen.sha256,
                           "tuned_ekf_tc": cfg.to_dict(), "pdr_nominal": vars(b.pdr),
                           "pdr_measured": st, "paths": {}}
    for n, (s, res, _) in runs.items():
        if res is None:
            continue
        inp = res.inputs
        xy, h = truth_walk(s, inp.t_s)
        ok = np.all(np.isfinite(xy), axis=1)
        rows = {}
        for m, rx_names in METHODS.items():
            rx = b.receiver_set(rx_names)
            terms = point_terms(b, 0, xy[ok], h[ok], b.transmitters, rx)
            corr = point_terms(b, 0, xy[ok], h[ok], b.transmitters, rx, infl=infl)
            si = terms["heard"].shape[1] - 1
            pc_nom = rms(posterior_bound(xy[ok], h[ok], terms["info"][:, si], b.pdr))
            pc_meas = rms(posterior_bound(xy[ok], h[ok], terms["info"][:, si], pdr_m))
            pc_meas_corr = rms(posterior_bound(xy[ok], h[ok], corr["info"][:, si], pdr_m))
            tr = res.tracks[m]
            e = rms(errors(tr, xy)[ok])
            own = rms(np.sqrt(tr.cov_m2[ok, 0, 0] + tr.cov_m2[ok, 1, 1]))
            t0 = time.perf_counter()
            orc = tune_filter(s, model, "ekf_tc", inputs=inp, methods=[m], base=cfg)
            k_meas = range_k_measured(s, inp, TABLE[m].wls)
            mcfg = cfg.replace(r_v_m2ps2=max(st["along_m"] ** 2, 1e-4),
                               r_psi_rad2=max(st["heading_white_rad"] ** 2, 1e-5),
                               p0_bias_rad2=max(st["heading_prior_rad"] ** 2, 1e-6),
                               q_bias_rad2ps=max(st["heading_rw_rad"] ** 2, 1e-8),
                               range_k=k_meas)
            e_meas = rms(errors(filter_track(inp, m, mcfg)[0], xy)[ok])
            rows[m] = {"rmse_m": e, "pcrlb_nominal_m": pc_nom, "pcrlb_measured_pdr_m": pc_meas,
                       "pcrlb_measured_pdr_corr_m": pc_meas_corr, "filter_own_std_m": own,
                       "ratio_nominal": e / pc_nom, "ratio_measured_pdr": e / pc_meas,
                       "ratio_measured_pdr_corr": e / pc_meas_corr,
                       "oracle_rmse_m": float(orc.score_m), "oracle_config": orc.config.to_dict(),
                       "oracle_ratio_measured_pdr_corr": float(orc.score_m) / pc_meas_corr,
                       "range_k_measured": k_meas, "measured_noise_rmse_m": e_meas,
                       "oracle_s": round(time.perf_counter() - t0, 1)}
            print(variant, n, m, json.dumps({k: round(v, 3) for k, v in rows[m].items()
                                             if isinstance(v, float)}), flush=True)
        out["paths"][n] = rows
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="planner-pcrlb-gap.json")
    ap.add_argument("--variants", nargs="*", default=["none", "no-body", "no-walls",
                                                       "no-body-no-walls"])
    a = ap.parse_args()
    t0 = time.perf_counter()
    doc: dict[str, Any] = {"version": __version__, "config": {"variants": a.variants,
                                                              "methods": list(METHODS)},
                           "inputs": {"scenario": str(REPLICA)}, "variants": {}}
    for v in a.variants:
        doc["variants"][v] = variant_run(v)
        print(v, json.dumps(doc["variants"][v]["pdr_measured"]), flush=True)
        Path(a.out).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    doc["elapsed_s"] = round(time.perf_counter() - t0, 1)
    Path(a.out).write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {a.out} ({doc['elapsed_s']} s)")


if __name__ == "__main__":
    main()
