"""Session summary: what ``pocketnav info`` prints.

The anchors-per-epoch histogram is the paper's Figure 4: for each 1 s epoch of the session, how many
distinct anchors were heard by the phone alone, and by the phone and the watch together.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pocketnav.epochs import EPOCH_S, distinct_anchors_per_epoch, histogram, n_epochs
from pocketnav.session import GAP_FACTOR, Session


def summarize(session: Session, epoch_s: float = EPOCH_S) -> dict[str, Any]:
    """A JSON-ready summary of a session (see ``pocketnav info --json``)."""
    t0, t1 = session.t_start_s, session.t_end_s
    out: dict[str, Any] = {"name": session.name, "duration_s": t1 - t0}
    imu = session.imu
    if imu is not None:
        dt = np.diff(imu.t_s)
        med = float(np.median(dt))
        out["imu"] = {
            "n": len(imu),
            "rate_hz": (len(imu) - 1) / float(imu.t_s[-1] - imu.t_s[0]),
            "jitter_s": float(np.std(dt)),
            "gaps": int(np.sum(dt > GAP_FACTOR * med)),
            "max_gap_s": float(dt.max()),
            "has_gyro": imu.has_gyro,
            "claimed_rate_hz": session.meta.get("devices", {}).get("phone", {}).get("imu_rate_hz_claimed"),
        }
    else:
        out["imu"] = {"n": 0, "rate_hz": None, "jitter_s": None, "gaps": 0}
    out["wifi"] = {}
    for dev in sorted(set(session.wifi) | {"phone", "watch"}):
        w = session.wifi.get(dev)
        out["wifi"][dev] = {
            "scans": 0 if w is None else w.n_scans,
            "measurements": 0 if w is None else len(w),
            "anchors_heard": 0 if w is None else int(np.unique(w.anchor_id).size),
        }
    n = n_epochs(t0, t1, epoch_s)
    per = {}
    groups = {"phone": ["phone"], "combined": ["phone", "watch"]}
    for name, devs in groups.items():
        counts = distinct_anchors_per_epoch([session.wifi[d] for d in devs if d in session.wifi], t0, n,
                                            epoch_s)
        per[name] = {"hist": histogram(counts), "ge3_share": float(np.mean(counts >= 3)),
                     "mean": float(np.mean(counts))}
    out["anchors_per_epoch"] = {"epoch_s": epoch_s, "n_epochs": n, **per}
    out["anchors"] = 0 if session.anchors is None else len(session.anchors)
    out["landmarks"] = 0 if session.landmarks is None else len(session.landmarks)
    out["has_truth"] = session.truth is not None
    out["repairs"] = dict(session.repairs)
    out["unknown_anchors"] = dict(session.unknown_anchors)
    return out


def format_summary(s: dict[str, Any]) -> str:
    """Human-readable text of :func:`summarize`'s result."""
    lines = [f"session {s['name']}: {s['duration_s']:.1f} s"]
    imu = s["imu"]
    if imu["n"]:
        lines.append(f"  IMU      {imu['n']} samples, {imu['rate_hz']:.2f} Hz mean, jitter "
                     f"{imu['jitter_s'] * 1e3:.2f} ms, {imu['gaps']} gaps (max interval "
                     f"{imu['max_gap_s'] * 1e3:.0f} ms){'' if imu['has_gyro'] else ', no gyroscope'}")
    else:
        lines.append("  IMU      none")
    for dev, w in s["wifi"].items():
        lines.append(f"  WiFi {dev:<6} {w['scans']} scans, {w['measurements']} measurements, "
                     f"{w['anchors_heard']} anchors")
    ape = s["anchors_per_epoch"]
    lines.append(f"  anchors per {ape['epoch_s']:g} s epoch ({ape['n_epochs']} epochs):")
    for name in ("phone", "combined"):
        h = ape[name]["hist"]
        label = "phone" if name == "phone" else "phone+watch"
        hist = " ".join(f"{j}:{c}" for j, c in enumerate(h))
        lines.append(f"    {label:<12} >=3 in {100 * ape[name]['ge3_share']:.1f} %  [{hist}]")
    lines.append(f"  {s['anchors']} anchors in table, {s['landmarks']} landmarks, "
                 f"truth: {'yes' if s['has_truth'] else 'no'}")
    rep = {k: v for k, v in s["repairs"].items() if v}
    if rep:
        lines.append("  repairs: " + ", ".join(f"{k}={v}" for k, v in rep.items()))
    if s["unknown_anchors"]:
        lines.append(f"  unknown anchors (dropped): {len(s['unknown_anchors'])}")
    pl = s.get("placement")  # added by pocketnav.pipeline.session_summary (the IMU block's pocket)
    if pl is not None:
        lines.append("  placement " + _pocket_text(pl))
        if pl.get("n_segments", 0) > 1:
            for seg in pl["segments"]:
                lines.append(f"    {seg['t_start_s']:.1f}-{seg['t_end_s']:.1f} s: " + _pocket_text(seg))
        if pl.get("changes"):  # hand and pocket within one log (imu.carry.carry_changes)
            lines.append("  placement changes (hand / pocket, by the turn rate while walking):")
            for c in pl["changes"]:
                lines.append(f"    {c['t0_s']:.1f}-{c['t1_s']:.1f} s: {c['placement']} "
                             f"({c['walking_s']:.0f} s of walking)")
    return "\n".join(lines)


def _pocket_text(p: dict[str, Any]) -> str:
    if p["label"] == "unknown":
        return f"unknown ({p.get('reason') or 'no cue'})"
    return f"{p['label']} (confidence {p['confidence']:.2f}, {p.get('cue') or 'geometry'} cue)"
