"""Compare the pitch-sign cues (``ImuConfig.sign_cue``): ``.venv/bin/python scripts/imu_sign_cues.py``.

Prints, for each cue of :data:`pocketnav.imu.config.SIGN_CUES`:

1. real ``sp_sw_har``: per placement, on the executions whose sign the seated posture decided (the
   reference), how often the gait cue and the impact cue (:func:`pocketnav.imu.placement.
   impact_log_ratio`) agree with it; and the per-placement pass shares of
   :func:`pocketnav.datasets.sp_sw_har.validate` with each ``sign_cue`` (what changes is the sign
   of the executions without a still seated posture);
2. the simulated replica (``pocketnav.sim.REPLICA``), every path in every pocket placement: whether
   the chosen sign is right (the thigh pitch rate correlates positively with the true pitch rate);
3. real ``oxford_steps`` (front pocket, accelerometer only): the step count errors per walk, and
   each cue's agreement with the seated posture where the walk has one.

``--accel-only`` prints instead why the impact cue fails on accelerometer-only back pockets
(issue 18): on ``sp_sw_har`` (gyroscope = the thigh's real rotation), the phase of the
accelerometer-only thigh pitch (:func:`pocketnav.imu.attitude.attitude_from_accel`'s default
gravity estimate) against the gyro-integrated pitch at the stride fundamental, per placement; and
two candidate cues that do not use the pitch extrema, against the seated posture on both datasets
(``sp_sw_har`` with its gyroscope and with the gyroscope dropped): the sign of the impact-weighted
forward specific force (:func:`forward_impact`), and the step phase
(:func:`pocketnav.imu.placement.step_phase_deg`: right when within 90 deg of a centre, the circular
mean over the OTHER subjects' seated ``sp_sw_har`` executions; oxford walks use the mean over all
of them). Also the all-data centre (:data:`pocketnav.imu.placement.STEP_PHASE_CENTRE_DEG`), and
where each oxford walk's still "seated" samples lie in time.

``--seated-bound`` prints whether an upper bound on the seated posture's pitch can tell handling
from sitting (issue 18): the median ``|th|`` and full pitch ``|atan2(f_x, -f_z)|`` of the seated
cue's still samples on every seated ``sp_sw_har`` execution (with the leave-subject-out excess of
the held-out subject's largest over the others') and every ``oxford_steps`` walk, and each walk's
step count with the seated cue switched off (``seated_min_s = 1e6``).

``--seated-hold`` asks whether a seated posture must be *held* (issue 18): the longest contiguous
still seated stretch of every ``sp_sw_har`` execution inside its labelled SEATED segments and of
every ``oxford_steps`` walk (with the still stretch around it), the signs right per minimum
duration with each fallback cue (gait, impact, step phase) against the labelled seated posture
(else the same subject's seated executions' forward axis), the leave-subject-out choices
(:func:`pocketnav.imu.cv.plateau_leave_group_out`) of the minimum, of the fallback and of the step
phase's margin (``ImuConfig.step_phase_min_cos``), a leave-walk-out check on ``oxford_steps``, and
its step counts with the chosen minimum.

Everything is computed here; docs/imu.md quotes this script's output.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections import defaultdict
from pathlib import Path

import numpy as np

from pocketnav.datasets import oxford_steps, sp_sw_har
from pocketnav.imu import ImuConfig, Placement, estimate_placement
from pocketnav.imu.config import SIGN_CUES
from pocketnav.imu.placement import STEP_PHASE_CENTRE_DEG, _pitch_rate
from pocketnav.records import ImuLog

REPO = Path(__file__).resolve().parents[1]


def sp_agreement(root: Path) -> None:
    agg: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0, 0, 0, 0])
    margin = ImuConfig().impact_min_log_ratio
    undecided = []
    # forward axis x_t (in the phone frame) of the seated-decided executions, per (subject,
    # placement): the same subject wearing the phone the same way gives the same axis
    ref: dict[tuple[str, str], list[np.ndarray]] = defaultdict(list)
    for info in sp_sw_har.discover(root):
        imu = sp_sw_har.load(info).imu
        pl = estimate_placement(imu, ImuConfig())
        if pl.sign_cue != "seated":
            x_imp = estimate_placement(imu, ImuConfig(sign_cue="impact")).mat_tb[0]
            p_g = estimate_placement(imu, ImuConfig(sign_cue="gait"))
            # the step phase's choice without a margin: keep the gait-chosen axis when within 90
            # deg of the centre; the default (sign_cue="step_phase") leaves |cos| < margin to gait
            keep = np.cos(np.radians(p_g.step_phase_deg - STEP_PHASE_CENTRE_DEG)) > 0
            undecided.append((info.execution_id, info.subject, info.placement, p_g.skewness,
                              p_g.impact_log_ratio, p_g.mat_tb[0], x_imp,
                              p_g.mat_tb[0] * (1.0 if keep else -1.0), pl.mat_tb[0], pl.sign_cue))
            continue
        ref[(info.subject, info.placement)].append(pl.mat_tb[0])
        a = agg[info.placement]
        a[0] += 1
        a[1] += bool(pl.gait_sign_agrees)
        a[2] += bool(pl.impact_sign_agrees)
        a[3] += pl.impact_sign_agrees is None
        # what sign_cue="impact" would choose without the seated posture: impact when measured
        # beyond the margin, else the gait cue
        decides = pl.impact_sign_agrees is not None and abs(pl.impact_log_ratio) >= margin
        a[4] += bool(pl.impact_sign_agrees) if decides else bool(pl.gait_sign_agrees)
        a[5] += bool(pl.step_phase_sign_agrees)
    print("sp_sw_har, executions decided by the seated posture: agreement with it")
    print("placement  n(seated)  gait agrees  impact agrees  impact not measured  "
          "sign_cue='impact' agrees  step phase agrees")
    for p in sp_sw_har.PLACEMENTS:
        if p in agg:
            n, g, i, u, e, sp = agg[p]
            print(f"{p:<10} {n:>9} {g:>12} {i:>14} {u:>20} {e:>25} {sp:>18}")
    print("\nexecutions without a still seated posture: skewness and impact log ratio for the "
          "gait-chosen sign (> 0: the cue says 'forward'); x_t . reference x_t (mean over the same "
          "subject's seated-decided executions in the same placement) with sign_cue 'gait' / 'impact' / "
          "the step phase without a margin / the default")
    n_ok = {"gait": 0, "impact": 0, "step phase": 0, "default (step phase, margin)": 0}
    n_ref = 0
    for eid, subj, p, sk, r, x_g, x_i, x_s, x_d, cue_d in undecided:
        xs = ref.get((subj, p))
        if not xs:
            print(f"  {eid} {p:<10} skew {sk:+.2f}  impact {r:+.2f}  (no reference)")
            continue
        m = np.mean(xs, axis=0)
        m /= np.linalg.norm(m)
        dg, di, ds, dd = float(x_g @ m), float(x_i @ m), float(x_s @ m), float(x_d @ m)
        n_ref += 1
        n_ok["gait"] += dg > 0
        n_ok["impact"] += di > 0
        n_ok["step phase"] += ds > 0
        n_ok["default (step phase, margin)"] += dd > 0
        print(f"  {eid} {p:<10} skew {sk:+.2f}  impact {r:+.2f}  gait {dg:+.2f}  impact {di:+.2f}  "
              f"step phase {ds:+.2f}  default {dd:+.2f} (by {cue_d})")
    print("  same sign as the reference: " + ", ".join(f"{k} {v}/{n_ref}" for k, v in n_ok.items()))


def sp_pass(root: Path) -> None:
    print("\nsp_sw_har validate: pass share per placement (n_pass / n)")
    res = {c: sp_sw_har.validate(root, ImuConfig(sign_cue=c)) for c in SIGN_CUES}
    print("placement  " + "  ".join(f"{c:>16}" for c in SIGN_CUES))
    for p in sp_sw_har.PLACEMENTS:
        cells = []
        for c in SIGN_CUES:
            s = res[c]["summary"]["per_placement"].get(p)
            cells.append(f"{s['share_pass']:6.1%} ({s['n_pass']}/{s['n']})" if s else "-")
        print(f"{p:<10} " + "  ".join(f"{x:>16}" for x in cells))
    for c in SIGN_CUES:
        fails = sorted(e for e, u in res[c]["units"].items() if not u["pass"])
        cues: dict[str, int] = defaultdict(int)
        for u in res[c]["units"].values():
            cues[u.get("sign_cue", "error")] += 1
        print(f"  {c}: failures {fails}; sign decided by {dict(cues)}")


def sim_check() -> None:
    from pocketnav.sim import PLACEMENTS, REPLICA, load_scenario
    from pocketnav.sim.engine import simulate_session

    print("\nsimulated replica: sign right (corr(thigh pitch rate, true pitch rate) > 0) per cue")
    sc = load_scenario(REPLICA)
    n_ok = dict.fromkeys(SIGN_CUES, 0)
    n = n_phase = 0
    for name in sc.path_names:
        for p in PLACEMENTS:
            walk = dataclasses.replace(sc.path(name), placement=p)
            sc_p = dataclasses.replace(sc, paths=tuple(walk if w.name == name else w for w in sc.paths))
            s = simulate_session(sc_p, name, rng=1)
            assert s.truth is not None and s.imu is not None
            true_rate = np.gradient(s.truth.extra["pitch_rad"], s.truth.t_s)
            true_rate = np.interp(s.imu.t_s, s.truth.t_s, true_rate)
            n += 1
            row = []
            for c in SIGN_CUES:
                cfg = ImuConfig(sign_cue=c)
                pl = estimate_placement(s.imu, cfg)
                ok = float(np.corrcoef(_pitch_rate(s.imu, pl.mat_tb, cfg), true_rate)[0, 1]) > 0
                n_ok[c] += ok
                row.append(f"{c}: {'right' if ok else 'WRONG'} (by {pl.sign_cue}, "
                           f"impact {pl.impact_log_ratio:+.2f})")
                if c == SIGN_CUES[0]:  # the step phase of this sign: would it keep a right sign?
                    keep = bool(np.cos(np.radians(pl.step_phase_deg - STEP_PHASE_CENTRE_DEG)) > 0)
                    ok_phase = keep == ok
                    n_phase += ok_phase
                    row.append(f"step phase {pl.step_phase_deg:+.0f} deg: {'right' if ok_phase else 'WRONG'}")
            print(f"  {name:<12} {p:<10} " + "; ".join(row))
    print("  " + ", ".join(f"{c}: {n_ok[c]}/{n} right" for c in SIGN_CUES)
          + f", step phase: {n_phase}/{n} right")


def oxford(root: Path) -> None:
    print("\noxford_steps validate: step count error per walk")
    res = {c: oxford_steps.validate(root, ImuConfig(sign_cue=c)) for c in SIGN_CUES}
    for wid in res[SIGN_CUES[0]]["units"]:
        print(f"  {wid:<45} " + "  ".join(f"{c} {res[c]['units'][wid]['count_error']:+.2%}"
                                         for c in SIGN_CUES))
    for c in SIGN_CUES:
        print(f"  {c}: all within 3 %: {res[c]['summary']['all_pass']}")
    print("oxford_steps placement (accelerometer only): sign cue, and agreement with the seated posture")
    for w in oxford_steps.discover(root):
        pl = estimate_placement(oxford_steps.load(w).imu, ImuConfig())
        print(f"  {w.walk_id:<45} decided by {pl.sign_cue}; gait agrees {pl.gait_sign_agrees}; "
              f"impact agrees {pl.impact_sign_agrees} (log ratio {pl.impact_log_ratio:+.2f})")


def _stride_phasors(t: np.ndarray, mask: np.ndarray, *xs: np.ndarray) -> list[complex]:
    """Fourier coefficients at the stride fundamental (peak 0.6-1.3 Hz of the first signal) of
    each signal on a 50 Hz grid, 2 s running mean removed, zero outside ``mask``."""
    tg = np.arange(t[0], t[-1], 0.02)
    mg = np.interp(tg, t, mask.astype(float)) > 0.5
    grid = []
    for x in xs:
        xg = np.interp(tg, t, x)
        xg = np.where(mg, xg - np.convolve(xg, np.ones(100) / 100, mode="same"), 0.0)
        grid.append(xg)
    f = np.fft.rfftfreq(8 * tg.size, 0.02)
    s = np.abs(np.fft.rfft(grid[0] * np.hanning(tg.size), 8 * tg.size))
    band = (f > 0.6) & (f < 1.3)
    z = np.exp(-2j * np.pi * float(f[band][np.argmax(s[band])]) * tg)
    return [complex(np.sum(g * z)) for g in grid]


def forward_impact(imu, mat_tb: np.ndarray, config: ImuConfig) -> float:  # noqa: ANN001
    """Impact-weighted mean of the forward specific force ``f_x`` (0.5 Hz high-passed, 0.1 s
    running mean) over the not-still samples, in units of its RMS; weight: the 8 Hz high-passed
    ``|f|`` energy, 5 Hz low-passed. Uses no pitch extremum."""
    from scipy.signal import butter, sosfiltfilt

    from pocketnav.imu.placement import lowpass, motion_masks, rotate_rows

    t = imu.t_s
    fs = 1.0 / float(np.median(np.diff(t)))
    fx = rotate_rows(imu.acc_b_mps2, mat_tb)[:, 0]
    fx = fx - lowpass(t, fx, 0.5)
    e = sosfiltfilt(butter(2, config.impact_highpass_hz / (0.5 * fs), "high", output="sos"),
                    np.linalg.norm(imu.acc_b_mps2, axis=1)) ** 2
    still, _ = motion_masks(imu, config)
    w = np.where(still, 0.0, lowpass(t, e, 5.0))
    k = max(int(0.1 * fs), 1)
    fxs = np.convolve(fx, np.ones(k) / k, mode="same")
    return float(np.sum(w * fxs) / np.sum(w) / np.sqrt(np.mean(fx[~still] ** 2)))


def accel_only(data: Path) -> None:
    import math

    from pocketnav.imu._kernels import lowpass_zero_phase
    from pocketnav.imu.attitude import GRAVITY_CUTOFF_HZ, GRAVITY_PASSES
    from pocketnav.imu.placement import (
        STEP_PHASE_CENTRE_DEG,
        _pitch_from_acc,
        motion_masks,
        rotate_rows,
    )


    cfg = ImuConfig()
    phase: dict[str, list[float]] = defaultdict(list)
    seated: list[dict] = []  # one row per (log, mode) whose sign the seated posture decided
    for info in sp_sw_har.discover(data / "sp_sw_har"):
        imu = sp_sw_har.load(info).imu
        pl = estimate_placement(imu, cfg)
        t = imu.t_s
        assert imu.gyr_b_radps is not None
        w = imu.gyr_b_radps @ pl.mat_tb[1]
        th_g = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(t))])
        f = np.ascontiguousarray(imu.acc_b_mps2)
        for _ in range(GRAVITY_PASSES):
            f = lowpass_zero_phase(np.ascontiguousarray(t), f, 1.0 / (2.0 * math.pi * GRAVITY_CUTOFF_HZ))
        th_a = _pitch_from_acc(rotate_rows(f, pl.mat_tb))
        still, _ = motion_masks(imu, cfg)
        cg, ca = _stride_phasors(t, ~still, th_g, th_a)
        phase[info.placement].append(float(np.degrees(np.angle(ca / cg))))
        for mode, log in (("gyro", imu), ("accel only", ImuLog(imu.t_s, imu.acc_b_mps2))):
            p_m = pl if mode == "gyro" else estimate_placement(log, cfg)
            if p_m.sign_cue == "seated":
                seated.append({"set": f"sp_sw_har ({mode}) {info.placement}", "group": info.subject,
                               "mode": mode, "impact": bool(p_m.impact_sign_agrees),
                               "forward": forward_impact(log, p_m.mat_tb, cfg) > 0,
                               "phase": p_m.step_phase_deg})
    print("sp_sw_har: phase of the accelerometer-only thigh pitch ahead of the gyro-integrated one at "
          "the stride fundamental (deg)")
    print("placement    n  median  |phase| > 60  |phase| > 90  range")
    for plc in sp_sw_har.PLACEMENTS:
        ph = np.asarray(phase[plc], dtype=float)
        print(f"{plc:<10} {ph.size:3d} {np.median(ph):+7.0f} {int(np.sum(np.abs(ph) > 60)):13d} "
              f"{int(np.sum(np.abs(ph) > 90)):13d}  {ph.min():+.0f} .. {ph.max():+.0f}")
    print("\noxford_steps: the still samples the seated cue reads (pitch beyond seated_pitch_deg), "
          "against the foot-switch walk")
    for wi in oxford_steps.discover(data / "oxford_steps"):
        walk = oxford_steps.load(wi)
        imu = walk.imu
        pl = estimate_placement(imu, cfg)
        still, _ = motion_masks(imu, cfg)
        f_t = rotate_rows(imu.acc_b_mps2, pl.mat_tb)
        sit = still & (np.abs(_pitch_from_acc(f_t)) > np.radians(cfg.seated_pitch_deg))
        t0, st = imu.t_s[0], walk.truth_step_t_s
        if sit.any():
            u = f_t[sit] / np.linalg.norm(f_t[sit], axis=1, keepdims=True)
            tilt = float(np.degrees(np.arccos(np.clip(-np.median(u[:, 2]), -1.0, 1.0))))
            where = (f"{int(sit.sum())} samples ({sit.sum() / np.sum(imu.t_s < imu.t_s[0] + 1.0):.2f} s), "
                     f"first at {imu.t_s[sit][0] - t0:.1f} s, last at {imu.t_s[sit][-1] - t0:.1f} s, "
                     f"gravity {tilt:.0f} deg from the walking thigh axis")
        else:
            where = "none"
        print(f"  {wi.walk_id:<50} steps {st[0] - t0:.1f}-{st[-1] - t0:.1f} s of "
              f"{imu.t_s[-1] - t0:.1f} s; sign by {pl.sign_cue}; seated samples: {where}")
        if pl.sign_cue == "seated":
            seated.append({"set": "oxford_steps " + ("back" if "BackPocket" in wi.walk_id else "front"),
                           "group": wi.walk_id, "mode": "accel only", "impact": bool(pl.impact_sign_agrees),
                           "forward": forward_impact(imu, pl.mat_tb, cfg) > 0, "phase": pl.step_phase_deg,
                           "walk": wi.walk_id})

    def centre(rows: list[dict]) -> float:
        return float(np.degrees(np.angle(np.mean([np.exp(1j * np.radians(r["phase"])) for r in rows]))))

    sp_gyro = [r for r in seated if r["mode"] == "gyro" and r["set"].startswith("sp_sw_har")]
    print(f"\nstep-phase centre, all {len(sp_gyro)} seated sp_sw_har executions: {centre(sp_gyro):+.1f} deg "
          f"(STEP_PHASE_CENTRE_DEG = {STEP_PHASE_CENTRE_DEG:+.1f})")
    folds = {}
    for s in sorted({r["group"] for r in sp_gyro}):
        folds[s] = centre([r for r in sp_gyro if r["group"] != s])
    print("leave-subject-out centres: " + ", ".join(f"{s} {c:+.0f}" for s, c in folds.items()))
    agg: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0, 0])
    for r in seated:
        c = folds.get(r["group"], centre(sp_gyro))
        a = agg[r["set"]]
        a[0] += 1
        a[1] += r["impact"]
        a[2] += r["forward"]
        a[3] += bool(np.isfinite(r["phase"]) and np.cos(np.radians(r["phase"] - c)) > 0)
        if "walk" in r:
            print(f"  {r['walk']:<50} step phase {r['phase']:+.0f} deg")
    print("\nagreement with the seated posture: impact cue (log ratio) / forward impact / step phase "
          "(held-out centre)")
    for k in sorted(agg):
        n, i, fi, n_ph = agg[k]
        print(f"  {k:<34} n {n:3d}  impact {i:3d}  forward impact {fi:3d}  step phase {n_ph:3d}")


def _walking_frame(imu: ImuLog, cfg: ImuConfig) -> tuple[Placement, np.ndarray, np.ndarray]:
    """The placement, the still samples and the walking frame the seated cue reads them in: z_t
    from the swinging samples' mean (thinned as :func:`estimate_placement` thins it), y_t the
    placement's swing axis with its final sign (the pitch zero turns about y_t only)."""
    from pocketnav.imu.placement import MAX_PLACEMENT_SAMPLES, motion_masks

    pl = estimate_placement(imu, cfg)
    still, swinging = motion_masks(imu, cfg)
    idx = np.flatnonzero(swinging)
    idx = idx[:: int(np.ceil(idx.size / MAX_PLACEMENT_SAMPLES))]
    z_t = -imu.acc_b_mps2[idx].mean(axis=0)
    z_t /= np.linalg.norm(z_t)
    y_t = pl.mat_tb[1]
    return pl, still, np.vstack([np.cross(y_t, z_t), y_t, z_t])


def _seated_stretch_deg(imu: ImuLog, cfg: ImuConfig) -> tuple[str, float, float, int]:
    """The seated cue's still samples (``|th| > seated_pitch_deg``, ``th`` within +-90 deg, in the
    walking frame that :func:`estimate_placement` reads them in): the sign cue, the median ``|th|``
    and the median full pitch ``|atan2(f_x, -f_z)|`` (which tells a thigh past horizontal), deg,
    and the number of those samples."""
    from pocketnav.imu.placement import _pitch_from_acc, rotate_rows

    pl, still, mat = _walking_frame(imu, cfg)  # |full pitch| does not depend on y_t's sign
    f_t = rotate_rows(imu.acc_b_mps2[still], mat)
    th = _pitch_from_acc(f_t)
    sit = np.abs(th) > np.radians(cfg.seated_pitch_deg)
    if not sit.any():
        return pl.sign_cue, float("nan"), float("nan"), 0
    full = np.abs(np.arctan2(f_t[sit, 0], -f_t[sit, 2]))
    return (pl.sign_cue, float(np.degrees(np.median(np.abs(th[sit])))),
            float(np.degrees(np.median(full))), int(sit.sum()))


def seated_bound(data: Path) -> None:
    """Issue 18: can an upper bound on the seated posture's pitch tell handling from sitting?"""
    cfg = ImuConfig()
    per: dict[str, list[float]] = defaultdict(list)
    print("sp_sw_har executions decided by the seated posture: median over the seated samples, deg")
    print("execution  placement  |th|  full pitch  samples")
    for info in sp_sw_har.discover(data / "sp_sw_har"):
        cue, th, full, n = _seated_stretch_deg(sp_sw_har.load(info).imu, cfg)
        if cue == "seated":
            per[info.subject].append(full)
            print(f"{info.execution_id:<10} {info.placement:<9} {th:5.1f} {full:11.1f} {n:8d}")
    allv = np.concatenate([per[s] for s in per])
    print(f"all {allv.size}: full pitch {allv.min():.1f} .. {allv.max():.1f}")
    print("leave-subject-out: the held-out subject's largest full pitch minus the other subjects' largest")
    for s in sorted(per):
        rest = max(max(v) for k, v in per.items() if k != s)
        print(f"  {s}: {max(per[s]):.1f} - {rest:.1f} = {max(per[s]) - rest:+.1f}")
    print("\noxford_steps walks: the same stretch, and the step count with the seated cue off "
          "(seated_min_s = 1e6: the sign by the gait cue)")
    counts = oxford_steps.validate(data / "oxford_steps", cfg)["units"]
    off = oxford_steps.validate(data / "oxford_steps", dataclasses.replace(cfg, seated_min_s=1e6))["units"]
    for wi in oxford_steps.discover(data / "oxford_steps"):
        cue, th, full, n = _seated_stretch_deg(oxford_steps.load(wi).imu, cfg)
        c, o = counts[wi.walk_id], off[wi.walk_id]
        print(f"  {wi.walk_id:<50} sign by {cue:<6} |th| {th:5.1f}  full pitch {full:5.1f}  samples {n:4d}  "
              f"steps {c['n_steps']} ({c['count_error']:+.1%}) / seated cue off {o['n_steps']} "
              f"({o['count_error']:+.1%}) of {c['n_true_steps']}")


HOLD_GRID_S = tuple(round(0.05 * k, 2) for k in range(0, 21))
"""Candidate minimum durations of one contiguous seated still stretch, s (0 to 1 s)."""
FALLBACKS = ("gait", "impact", "step phase")


def _runs(mask: np.ndarray, t: np.ndarray) -> list[tuple[int, int, float]]:
    """Contiguous runs of ``mask``: (first, last, duration = span + one median interval)."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    first, last = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
    dt = float(np.median(np.diff(t)))
    return [(int(a), int(b), float(t[b] - t[a] + dt)) for a, b in zip(first, last, strict=True)]


def _hold_unit(imu: ImuLog, cfg: ImuConfig) -> dict:
    """One log: the seated cue's still tilted samples in the final-sign walking frame, their
    contiguous runs, and each sign cue's vote (+1 keeps the default's forward axis, -1 flips it)."""
    from pocketnav.imu.placement import _pitch_from_acc, rotate_rows

    # the default's final sign: th > 0 on a seated thigh means "keep"
    pl, still, mat = _walking_frame(imu, cfg)
    th = _pitch_from_acc(rotate_rows(imu.acc_b_mps2, mat))
    sit = still & (np.abs(th) > np.radians(cfg.seated_pitch_deg))
    r = pl.impact_log_ratio
    gait = 1 if pl.skewness >= 0 else -1
    impact = (1 if r > 0 else -1) if np.isfinite(r) and abs(r) >= cfg.impact_min_log_ratio else gait
    # each seated stretch with the still stretch around it (any tilt: "a stillness sustained")
    still_runs = _runs(still, imu.t_s)
    starts = np.asarray([a for a, _, _ in still_runs], dtype=int)
    runs = []
    for a, b, d in _runs(sit, imu.t_s):
        k = int(np.searchsorted(starts, a, side="right")) - 1
        runs.append((a, b, d, still_runs[k][2]))
    return {"cue": pl.sign_cue, "th": th, "sit": sit, "runs": runs, "t": imu.t_s,
            "x_t": pl.mat_tb[0], "gait": gait, "impact": impact, "phase": pl.step_phase_deg}


def _hold_vote(u: dict, hold_s: float, fallback: str, centre_deg: float, measure: int = 2,
               min_cos: float = ImuConfig().step_phase_min_cos) -> int:
    """The sign (+1 keep / -1 flip) with the rule "seated = the samples of the contiguous seated
    still stretches that last at least ``hold_s``" (``measure`` 2: the tilted stretch itself, 3:
    the still stretch around it) by their median pitch, else ``fallback`` (the step phase: the
    gait cue when ``|cos(phase - centre)| < min_cos``)."""
    held = [(r[0], r[1]) for r in u["runs"] if r[measure] >= hold_s - 1e-9]
    if held:
        k = np.concatenate([np.arange(a, b + 1) for a, b in held])
        return 1 if np.median(u["th"][k]) > 0 else -1
    c = np.cos(np.radians(u["phase"] - centre_deg))
    if fallback == "step phase" and np.isfinite(c) and abs(c) >= min_cos:
        return 1 if c > 0 else -1
    return int(u["impact"] if fallback == "impact" else u["gait"])


def seated_hold(data: Path) -> None:
    """Issue 18: a seated posture must be held. Durations of the seated cue's contiguous still
    stretches (in and outside the labelled SEATED segments of sp_sw_har, and on oxford), and the
    leave-subject-out choice of a minimum duration and of the fallback cue."""
    from pocketnav.imu.cv import plateau_leave_group_out

    cfg = ImuConfig()
    units: dict[str, dict] = {}
    print("sp_sw_har: longest contiguous seated still stretch inside the labelled SEATED segments, s "
          "(and the labelled SEATED segments' durations)")
    for info in sp_sw_har.discover(data / "sp_sw_har"):
        ex = sp_sw_har.load(info)
        u = _hold_unit(ex.imu, cfg)
        lab = ex.labels
        in_seated = [r[2] for r in u["runs"] if lab[(r[0] + r[1]) // 2] == "SEATED"]
        still_in = [r[3] for r in u["runs"] if lab[(r[0] + r[1]) // 2] == "SEATED"]
        outside = [round(r[2], 2) for r in u["runs"] if lab[(r[0] + r[1]) // 2] != "SEATED"]
        u.update(subject=info.subject, placement=info.placement, longest=max(in_seated, default=0.0),
                 longest_still=max(still_in, default=0.0))
        # the truth: the labelled SEATED still tilted samples' sign, else the same subject's
        # seated-decided executions' forward axis (below)
        k = u["sit"] & (lab == "SEATED")
        u["truth"] = (1 if np.median(u["th"][k]) > 0 else -1) if k.any() else 0
        units[info.execution_id] = u
        segs = [round(b - a, 2) for lab_, a, b in ex.segments() if lab_ == "SEATED"]
        print(f"  {info.execution_id} {info.placement:<9} {u['longest']:.2f} (still around it "
              f"{u['longest_still']:.2f}; SEATED {segs}; "
              f"stretches outside SEATED {outside})")
    ref: dict[tuple[str, str], list[np.ndarray]] = defaultdict(list)
    for u in units.values():
        if u["cue"] == "seated" and u["truth"]:
            ref[(u["subject"], u["placement"])].append(u["x_t"] * u["truth"])
    for u in units.values():
        if not u["truth"] and ref.get((u["subject"], u["placement"])):
            u["truth"] = 1 if float(u["x_t"] @ np.mean(ref[(u["subject"], u["placement"])], axis=0)) > 0 else -1
    lg = np.asarray([u["longest"] for u in units.values() if u["cue"] == "seated"])
    print(f"seated-decided executions ({lg.size}): longest stretch in SEATED {lg.min():.2f} .. {lg.max():.2f} s, "
          f"median {np.median(lg):.2f}; below 0.2 / 0.3 / 0.4 / 0.5 s: "
          + " / ".join(str(int(np.sum(lg < x))) for x in (0.2, 0.3, 0.4, 0.5)))
    ids = [e for e, u in units.items() if u["truth"]]
    groups = [units[e]["subject"] for e in ids]
    # the step phase's centre per held-out subject (as --accel-only), from the truth signs
    def centre(keep: list[str]) -> float:
        z = [np.exp(1j * np.radians(units[e]["phase"] + (0 if units[e]["truth"] > 0 else 180)))
             for e in keep if np.isfinite(units[e]["phase"])]
        return float(np.degrees(np.angle(np.mean(z))))
    folds = {g: centre([e for e, gg in zip(ids, groups, strict=True) if gg != g]) for g in set(groups)}
    # the step phase's margin: with the seated cue off (every execution signed by the fallback)
    margins = tuple(round(0.05 * k, 2) for k in range(0, 20))
    sc_m = np.asarray([[1.0 if _hold_vote(units[e], np.inf, "step phase", folds[units[e]["subject"]],
                                          min_cos=mc) == units[e]["truth"] else -1.0 for mc in margins]
                       for e in ids])
    print("\nstep-phase cue without the seated posture, the gait cue below the margin |cos(phase - "
          f"centre)| (held-out centre): sign right of {len(ids)} per margin "
          + ", ".join(f"{mc:g}" for mc in margins))
    print("  " + " ".join(str(int(c)) for c in (sc_m > 0).sum(axis=0)))
    ch = plateau_leave_group_out(sc_m, groups)
    per_g = {g: ch[groups.index(g)] for g in sorted(set(groups))}
    held = sum(int(np.sum(sc_m[np.asarray(groups) == g, j] > 0)) for g, j in per_g.items())
    tot = sc_m.sum(axis=0)
    best = np.flatnonzero(tot == tot.max())
    print("  leave-subject-out (plateau_leave_group_out): " + ", ".join(f"{g} {margins[j]:g}" for g, j in per_g.items())
          + f"; held out {held}/{len(ids)} right; all-data choice {margins[int(best[(best.size - 1) // 2])]:g} "
          f"(ImuConfig.step_phase_min_cos = {cfg.step_phase_min_cos:g}); the gait cue alone: "
          f"{int(np.sum([_hold_vote(units[e], np.inf, 'gait', 0.0) == units[e]['truth'] for e in ids]))}/{len(ids)}")
    names = {2: "the seated stretch itself", 3: "the still stretch around it"}
    all_data: dict[int, float] = {}
    for m, name in names.items():
        score = {f: np.asarray([[float(_hold_vote(units[e], h, f, folds[units[e]["subject"]], m)
                                       == units[e]["truth"]) for h in HOLD_GRID_S] for e in ids])
                 for f in FALLBACKS}
        print(f"\nminimum duration of {name}: sign right (of {len(ids)} executions with a reference) "
              "per grid point " + ", ".join(f"{h:g}" for h in HOLD_GRID_S) + " s")
        for f in FALLBACKS:
            print(f"  fallback {f:<10} " + " ".join(f"{int(c)}" for c in score[f].sum(axis=0)))
        for f in FALLBACKS:  # each fallback on its own: the held-out minimum per subject
            ch_f = plateau_leave_group_out(score[f], groups)
            by_g = {g: HOLD_GRID_S[ch_f[groups.index(g)]] for g in sorted(set(groups))}
            n_f = sum(int(score[f][i, ch_f[i]]) for i in range(len(ids)))
            print(f"  fallback {f} alone, leave-subject-out minimum: "
                  + ", ".join(f"{g} {h:g}" for g, h in by_g.items()) + f"; held out {n_f}/{len(ids)} right")
        print("  leave-subject-out: the fallback and then the minimum (plateau_leave_group_out) "
              "chosen on the other subjects, the held-out subject's signs at that choice")
        n_right = 0
        for g in sorted(set(groups)):
            train = np.asarray(groups) != g
            f = max(FALLBACKS, key=lambda f: (score[f][train].sum(axis=0).max(), -FALLBACKS.index(f)))
            j = plateau_leave_group_out(score[f], groups)[groups.index(g)]
            right = int(score[f][~train, j].sum())
            n_right += right
            print(f"    {g}: fallback {f}, minimum {HOLD_GRID_S[j]:g} s: {right}/{int((~train).sum())} right")
        f = max(FALLBACKS, key=lambda f: (score[f].sum(axis=0).max(), -FALLBACKS.index(f)))
        tot = score[f].sum(axis=0)
        best = np.flatnonzero(tot == tot.max())
        all_data[m] = HOLD_GRID_S[int(best[(best.size - 1) // 2])]
        wrong = [e for e, v in zip(ids, score[f][:, HOLD_GRID_S.index(all_data[m])], strict=True) if v <= 0]
        print(f"    held out: {n_right}/{len(ids)} right; all-data choice: fallback {f}, "
              f"minimum {all_data[m]:g} s (the centre of the best plateau, "
              f"{HOLD_GRID_S[int(best[0])]:g}-{HOLD_GRID_S[int(best[-1])]:g} s); wrong there: {wrong}")
    print("\noxford_steps: contiguous seated still stretches (start s after the log's start, duration s)")
    ox: dict[str, dict] = {}
    for wi in oxford_steps.discover(data / "oxford_steps"):
        walk = oxford_steps.load(wi)
        u = _hold_unit(walk.imu, cfg)
        t0, st = u["t"][0], walk.truth_step_t_s
        stretches = ", ".join(f"{u['t'][r[0]] - t0:.2f} s: {r[2]:.3f} s (still {r[3]:.3f} s)"
                              for r in u["runs"]) or "none"
        print(f"  {wi.walk_id:<50} steps {st[0] - t0:.1f}-{st[-1] - t0:.1f} s; sign by {u['cue']}; {stretches}")
        ox[wi.walk_id] = u
    for m, name in names.items():
        print(f"oxford_steps with the all-data minimum of {name} ({all_data[m]:g} s): seated reference kept on "
              + ", ".join(w.split("/")[-1] for w, u in ox.items() if any(r[m] >= all_data[m] for r in u["runs"])))
        print(f"  leave-walk-out, every stretch outside the foot-switch walk is handling: the minimum that "
              f"rejects the OTHER walks' stretches, and the sp_sw_har seated postures ({lg.size}) it keeps")
        for w in ox:
            mx = max((r[m] for v, u in ox.items() if v != w for r in u["runs"]), default=0.0)
            keep = sum(u["cue"] == "seated" and any(r[m] > mx for r in u["runs"]) for u in units.values())
            own = any(r[m] > mx for r in ox[w]["runs"])
            print(f"    {w.split('/')[-1]:<40} > {mx:.3f} s: own stretch kept {own}; sp_sw_har kept {keep}")
    # the held-posture rule on oxford, measured through seated_min_s (a total): on these walks it
    # keeps exactly the walks whose longest stretch reaches the minimum (checked here)
    h = all_data[2]
    same = all((max((r[2] for r in u["runs"]), default=0.0) >= h) == (sum(r[2] for r in u["runs"]) >= h)
               for u in ox.values())
    cfg_h = dataclasses.replace(cfg, seated_min_s=h)
    cfg = dataclasses.replace(cfg, seated_min_s=0.2)  # "before": the minimum until issue 18's 4th round
    print(f"\noxford_steps with seated_min_s = {h:g} s (the same walks keep a seated reference as with "
          f"the contiguous rule: {same}); steps, error, leave-walk-out error, sign cue, impact cue "
          "agrees with the seated posture, before (0.2 s) -> after")
    before = oxford_steps.validate(data / "oxford_steps", cfg)["units"]
    after = oxford_steps.validate(data / "oxford_steps", cfg_h)["units"]
    for wi in oxford_steps.discover(data / "oxford_steps"):
        imu = oxford_steps.load(wi).imu
        cells = []
        for c, res in ((cfg, before), (cfg_h, after)):
            pl = estimate_placement(imu, c)
            u = res[wi.walk_id]
            cells.append(f"{u['n_steps']}/{u['n_true_steps']} {u['count_error']:+.2%} "
                         f"(lwo {u['leave_walk_out']['count_error']:+.2%}) {pl.sign_cue} "
                         f"{pl.impact_sign_agrees}")
        print(f"  {wi.walk_id.split('/')[-1]:<36} " + " -> ".join(cells))
    print("where the counts differ: our steps more than 0.3 s outside the foot-switch span, and ours "
          "minus the truth in the first / last 10 s of the log, before -> after")
    from pocketnav.imu import run_imu

    for wi in oxford_steps.discover(data / "oxford_steps"):
        if before[wi.walk_id]["n_steps"] == after[wi.walk_id]["n_steps"]:
            continue
        walk = oxford_steps.load(wi)
        tt, t = walk.truth_step_t_s, walk.imu.t_s
        cells = []
        for c in (cfg, cfg_h):
            ts = np.asarray(run_imu(walk.imu, (0.0, 0.0, 0.0), config=c).steps.t_s)
            out = int(np.sum((ts < tt[0] - 0.3) | (ts > tt[-1] + 0.3)))
            first = int(np.sum(ts < t[0] + 10.0) - np.sum(tt < t[0] + 10.0))
            last = int(np.sum(ts > t[-1] - 10.0) - np.sum(tt > t[-1] - 10.0))
            cells.append(f"outside {out}, first 10 s {first:+d}, last 10 s {last:+d}")
        print(f"  {wi.walk_id.split('/')[-1]:<36} " + " -> ".join(cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=(REPO / ".." / "shared" / "data").resolve())
    ap.add_argument("--accel-only", action="store_true")
    ap.add_argument("--seated-bound", action="store_true")
    ap.add_argument("--seated-hold", action="store_true")
    args = ap.parse_args()
    if args.seated_hold:
        seated_hold(args.data)
        return
    if args.accel_only:
        accel_only(args.data)
        return
    if args.seated_bound:
        seated_bound(args.data)
        return
    sp_agreement(args.data / "sp_sw_har")
    sp_pass(args.data / "sp_sw_har")
    sim_check()
    oxford(args.data / "oxford_steps")


if __name__ == "__main__":
    main()
