"""What ``pocketnav venue info VENUE`` (and ``pocketnav info VENUE``) prints: a learnt venue at a
glance, from its file alone.

:func:`venue_summary` gathers, as one JSON-able dict: the file's format and the pocketnav that
wrote it, the georeference, the survey (walks, routes, landmarks, floors), the floors' pressure
levels (and the heights they mean, at :data:`M_PER_HPA`), the step model (the venue's Weinberg
constant, each phone's partially pooled one, the stair factor), the heading (offset, spread, the
building's directions, the step heading's source), the radio (transmitters by kind and by how
their position was found, the fingerprint map's points per floor), the documented beacons against
the survey's estimates, and the filter settings the leave-route-out chose with its score.
:func:`format_venue_summary` renders it as text.

A documented beacon **disagrees** with the survey when the survey's estimate is on another floor
or further from the documented position than :data:`DISAGREE_SIGMAS` times the estimate's own
position uncertainty (``sigma_m``); the filter uses the documented position either way
(``docs/real_venue.md``).
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

from pocketnav.venue.model import FORMAT_NAME, FORMAT_VERSION, Venue

M_PER_HPA = 8.3
"""Height of one hPa of pressure near sea level, m (what the levels mean as heights; the filter
uses the pressures themselves)."""

DISAGREE_SIGMAS = 3.0
"""A documented beacon disagrees beyond this many of the estimate's ``sigma_m`` (module
docstring)."""


def _deg(rad: float) -> float:
    return round(math.degrees(rad), 1)


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _beacons(tx: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    out = []
    for name, e in sorted(tx.items()):
        if e.get("position_source") != "documented":
            continue
        d, sig = e.get("documented_vs_estimate_m"), e.get("sigma_m")
        other_floor = e.get("estimate_floor") is not None and e.get("estimate_floor") != e["floor"]
        far = d is not None and sig is not None and d > DISAGREE_SIGMAS * sig
        out.append({"transmitter": name, "floor": e["floor"], "estimate_floor":
                    e.get("estimate_floor"), "documented_vs_estimate_m": d, "sigma_m": sig,
                    "disagrees": bool(other_floor or far)})
    return out


def venue_summary(v: Venue, path: str | Path | None = None) -> dict[str, Any]:
    """The venue at a glance (module docstring)."""
    fp = v.fingerprints
    prm = v.params
    chosen = v.cv.get("chosen") or {}
    tx = v.transmitters
    levels = {int(k): float(p) for k, p in sorted(v.levels_hpa.items())}
    p_lowest = max(levels.values()) if levels else 0.0  # the highest pressure: the lowest floor
    return {
        "file": None if path is None else str(path),
        "format": FORMAT_NAME, "version": FORMAT_VERSION,
        "written_by": v.config.get("pocketnav_version"),
        "frame": None if v.frame is None else v.frame.to_dict(),
        "building": v.config.get("building"),
        "survey": {"walks": len(v.survey),
                   "routes": len({w.get("route") for w in v.survey if w.get("route")}),
                   "landmarks": sum(int(w.get("n_landmarks", 0)) for w in v.survey),
                   "floors": sorted({int(f) for w in v.survey for f in w.get("floors", [])}),
                   "unreadable": len(v.config.get("unreadable") or [])},
        "floors": {"levels_hpa": levels, "source": v.levels_source,  # heights above the lowest
                   "height_m": {f: round((p_lowest - p) * M_PER_HPA, 1) for f, p in levels.items()}},
        "steps": {"weinberg_k": v.weinberg_k, "stair_factor": v.stair_factor,
                  "per_device": {d: {k: e[k] for k in ("weinberg_k", "weinberg_k_own",
                                                       "weinberg_k_se", "pooling_weight",
                                                       "n_walks") if k in e}
                                 for d, e in sorted(v.per_device.items())}},
        "heading": {"offset_deg": _deg(v.heading_offset_rad),
                    "spread_deg": _deg(v.heading_spread_rad),
                    "directions_deg": [_deg(a) for a in v.directions_rad],
                    "source": ("gyro" if v.heading_gyro_dps > 0 else
                               "yaw blended with the gyro" if v.heading_tau_s > 0 else "yaw"),
                    "gyro_bias_threshold_dps": v.heading_gyro_dps,
                    "blend_tau_s": v.heading_tau_s, "arbiter_steps": v.heading_arbiter_steps},
        "radio": {"transmitters": len(tx),
                  "by_kind": dict(sorted(Counter(n.split(":", 1)[0] for n in tx).items())),
                  "by_position_source": dict(sorted(Counter(str(e.get("source"))
                                                            for e in tx.values()).items())),
                  "fingerprint": None if fp is None else {
                      "k": fp.k, "windows_s": dict(fp.windows_s), "transmitters":
                      len(fp.transmitters), "points": len(fp.xy_m),
                      "points_per_floor": {int(f): n for f, n in
                                           sorted(Counter(int(x) for x in fp.floor).items())}},
                  "documented_beacons": _beacons(tx)},
        "filter": {"radio_fixes_sigma_m": _finite(prm.fix_sigma_m),
                   "knn_radius_m": _finite(prm.knn_radius_m),
                   "building_direction_gate_deg": _deg(prm.hde_gate_rad),
                   "corridor_gate_m": prm.corridor_gate_m,
                   "own_path_gate_m": prm.own_path_gate_m},
        "leave_route_out": {"p75_m": chosen.get("p75_m"), "floor_hit": chosen.get("floor_hit"),
                            "best_p75_m": (v.cv.get("best") or {}).get("p75_m"),
                            "standard_error_m": v.cv.get("standard_error_m"),
                            "protocol": v.cv.get("protocol")},
        "notes": list(v.notes),
    }


def _on_off(v: float | None, unit: str) -> str:
    return "off" if not v else f"{v:g} {unit}"


def format_venue_summary(s: dict[str, Any]) -> str:
    """:func:`venue_summary` as text, one topic a line."""
    sv, st, hd, rd, fl, cv = (s["survey"], s["steps"], s["heading"], s["radio"], s["filter"],
                              s["leave_route_out"])
    fr = s["frame"]
    lines = [f"{s['file'] or 'venue'}: {s['format']} v{s['version']} (written by pocketnav "
             f"{s['written_by'] or '?'})"
             + (f", origin {fr['lat0_deg']:.6f}, {fr['lon0_deg']:.6f} ({fr.get('origin')})"
                if fr else ", no georeference")]
    lines.append(f"survey: {sv['walks']} walks, {sv['routes']} routes, {sv['landmarks']} "
                 f"landmarks, floors {', '.join(map(str, sv['floors']))}"
                 + (f"; {sv['unreadable']} recordings not read" if sv["unreadable"] else ""))
    lv = s["floors"]
    low = min(lv["levels_hpa"]) if lv["levels_hpa"] else None
    lines.append("floors: " + ", ".join(f"{f} at {p:+.3f} hPa ({lv['height_m'][f]:.1f} m)"
                                        for f, p in lv["levels_hpa"].items())
                 + f" (heights above floor {low}; {lv['source']})")
    phones = "; ".join(f"{d} {e['weinberg_k']:.3f}" + (
        f" (own {e['weinberg_k_own']:.3f} +- {e['weinberg_k_se']:.3f}, pooling weight "
        f"{e['pooling_weight']:.2f})" if "weinberg_k_own" in e else "")
        for d, e in st["per_device"].items())
    lines.append(f"steps: Weinberg constant {st['weinberg_k']:.3f}" + (f"; per phone: {phones}"
                                                                       if phones else "")
                 + f"; stair factor {st['stair_factor']:.2f}")
    src = hd["source"] + (f" (bias above {hd['gyro_bias_threshold_dps']:g} deg/s taken out"
                          + (f", arbiter {hd['arbiter_steps']:g} steps" if hd["arbiter_steps"]
                             else "") + ")" if hd["source"] == "gyro" else "")
    lines.append(f"heading: {src}; offset {hd['offset_deg']:.1f} deg, spread "
                 f"{hd['spread_deg']:.1f} deg; building directions "
                 + ", ".join(f"{a:.1f}" for a in hd["directions_deg"]) + " deg")
    fp = rd["fingerprint"]
    lines.append(f"radio: {rd['transmitters']} transmitters ("
                 + ", ".join(f"{k} {n}" for k, n in rd["by_kind"].items()) + "; positions: "
                 + ", ".join(f"{k} {n}" for k, n in rd["by_position_source"].items()) + ")"
                 + ("" if fp is None else
                    f"; fingerprint map {fp['points']} points ("
                    + ", ".join(f"floor {f}: {n}" for f, n in fp["points_per_floor"].items())
                    + f"), k {fp['k']}, windows "
                    + ", ".join(f"{k} {w:g} s" for k, w in fp["windows_s"].items())))
    bc = rd["documented_beacons"]
    if bc:
        bad = [b for b in bc if b["disagrees"]]
        lines.append(f"documented beacons: {len(bc)}, {len(bad)} disagreeing with the survey"
                     + f" (on another floor, or beyond {DISAGREE_SIGMAS:g} times the estimate's "
                       "sigma)"
                     + "".join(f"; {b['transmitter']} {b['documented_vs_estimate_m']:.1f} m off"
                               + (f" ({b['documented_vs_estimate_m'] / b['sigma_m']:.1f} sigma)"
                                  if b["sigma_m"] else "")
                               + (f", estimated on floor {b['estimate_floor']} (documented "
                                  f"{b['floor']})" if b["estimate_floor"] != b["floor"] else "")
                               for b in bad))
    lines.append(f"filter: radio fixes {_on_off(fl['radio_fixes_sigma_m'], 'm')}"
                 + (f" (kNN within {fl['knn_radius_m']:g} m)" if fl["knn_radius_m"] else "")
                 + f", building directions {_on_off(fl['building_direction_gate_deg'], 'deg')}"
                 f", corridors {_on_off(fl['corridor_gate_m'], 'm')}, own path "
                 f"{_on_off(fl['own_path_gate_m'], 'm')}")
    if cv["p75_m"] is not None:
        lines.append(f"leave-route-out: p75 {cv['p75_m']:.2f} m, floor hit "
                     f"{100 * cv['floor_hit']:.1f} %"
                     + (f" (best {cv['best_p75_m']:.2f} +- {cv['standard_error_m']:.2f} m; the "
                        "simplest setting within one standard error)"
                        if cv["best_p75_m"] is not None and cv["standard_error_m"] is not None
                        else ""))
    lines += [f"note: {n}" for n in s["notes"]]
    return "\n".join(lines)


__all__ = ["venue_summary", "format_venue_summary", "DISAGREE_SIGMAS", "M_PER_HPA"]
