"""Where the heading error between turns comes from (issue 12): is the yaw's segment-to-segment
offset a property of the building (a magnetic map other routes could teach) or of the walk?

For every straight landmark-to-landmark segment on one floor (at least ``MIN_SEGMENT_M`` long) of
every IPIN 2023 training logfile, the segment's heading offset is the circular mean over its steps
of ``segment direction - phone yaw``, minus the walk's own length-weighted mean offset (what the
venue's constant offset and the filter's bias take out). The script then measures how well that
offset is predicted by

- the same segment of the other repetitions of the same route (correlation);
- the next segment of the same walk (correlation);
- the other routes' survey steps near the segment (within ``--radius`` m, same floor; any
  direction, and within 45 deg of the segment's direction), leave-route-out: the circular mean of
  their offsets, each relative to the fold's venue offset;
- the walking direction (a hard- or soft-iron error of the phone would make the offset a function
  of the heading): a least-squares fit on ``1, cos(h psi), sin(h psi)`` up to harmonic 3, leave-
  route-out, segments weighted by their steps.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/venue_heading_terms.py --out OUT [--radius 2 4 8]

writes ``OUT/venue_heading_terms.json`` (version, commit, the inputs' SHA-256) and prints it.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.csvio import file_sha256
from pocketnav.datasets import ipin2023
from pocketnav.reference import step_reference_positions
from pocketnav.validate import code_revision
from pocketnav.venue.build import calibrate_pdr
from pocketnav.venue.walk import Walk

sys.path.insert(0, str(Path(__file__).resolve().parent))
from venue_error_budget import ROUTE_RE, training_walks  # noqa: E402

MIN_SEGMENT_M = 3.0
MIN_NEAR_STEPS = 5


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


def step_rows(w: Walk) -> dict[str, np.ndarray]:
    """Per step: inside a usable segment, its segment, reference position, floor, the segment's
    direction and ``direction - yaw``."""
    lm, fl = w.landmarks, w.landmarks_floor
    assert lm is not None and fl is not None and w.step_yaw_rad is not None
    seg = np.searchsorted(lm.t_s, w.steps_t_s, side="left") - 1
    ok = (seg >= 0) & (seg < len(lm) - 1)
    d = np.diff(lm.x_m) + 1j * np.diff(lm.y_m)
    good = (np.abs(d) >= MIN_SEGMENT_M) & (fl[1:] == fl[:-1])
    s = np.clip(seg, 0, len(d) - 1)
    ok &= good[s]
    return {"ok": ok, "seg": seg, "pos": step_reference_positions(lm, w.steps_t_s, w.steps_t_s),
            "floor": fl[s], "dir": np.angle(d[s]), "off": np.angle(d[s]) - w.step_yaw_rad}


def segment_offsets(rows: dict[str, np.ndarray]) -> dict[int, tuple[float, float, int]]:
    """Per segment: its offset relative to the walk's step-weighted mean, direction, steps."""
    out: dict[int, tuple[complex, float, int]] = {}
    for s in np.unique(rows["seg"][rows["ok"]]):
        m = rows["ok"] & (rows["seg"] == s)
        out[int(s)] = (complex(np.mean(np.exp(1j * rows["off"][m]))), float(rows["dir"][m][0]),
                       int(m.sum()))
    c = np.angle(sum(z / abs(z) * n for z, _, n in out.values()))
    return {s: (float(_wrap(np.array(np.angle(z) - c))), d, n) for s, (z, d, n) in out.items()}


def _corr(pairs: list[tuple[float, float]]) -> dict[str, Any]:
    p = np.array(pairs, dtype=float).reshape(-1, 2)
    r = float(np.corrcoef(p.T)[0, 1]) if len(p) > 2 else None
    return {"n": len(p), "correlation": r}


def study(walks: dict[str, Walk], radii: Sequence[float]) -> dict[str, Any]:
    route = {n: ROUTE_RE.search(n).group(1) for n in walks}  # type: ignore[union-attr]
    rows = {n: step_rows(w) for n, w in walks.items()}
    seg = {n: segment_offsets(r) for n, r in rows.items()}
    all_off = np.array([o for s in seg.values() for o, _, _ in s.values()])
    weights = np.array([k for s in seg.values() for _, _, k in s.values()], dtype=float)
    res: dict[str, Any] = {"n_segments": len(all_off),
                           "rms_offset_deg": float(np.degrees(np.sqrt(np.average(
                               all_off ** 2, weights=weights))))}
    reps = []
    for r in sorted(set(route.values())):
        ns = [n for n in walks if route[n] == r]
        for i, a in enumerate(ns):
            for b in ns[i + 1:]:
                reps += [(seg[a][s][0], seg[b][s][0]) for s in seg[a] if s in seg[b]]
    res["same_route_other_repetition"] = _corr(reps)
    res["next_segment_same_walk"] = _corr([(s[k][0], s[k + 1][0]) for s in seg.values()
                                           for k in s if k + 1 in s])
    near: dict[str, Any] = {}
    for rad in radii:
        anyd: list[tuple[float, float]] = []
        samed: list[tuple[float, float]] = []
        for r in sorted(set(route.values())):
            tr = [n for n in walks if route[n] != r]
            c = calibrate_pdr([walks[n] for n in tr])["heading_offset_rad"]
            P = np.vstack([rows[n]["pos"][rows[n]["ok"]] for n in tr])
            F = np.concatenate([rows[n]["floor"][rows[n]["ok"]] for n in tr])
            off_tr = np.concatenate([rows[n]["off"][rows[n]["ok"]] for n in tr]) - c
            D = np.concatenate([rows[n]["dir"][rows[n]["ok"]] for n in tr])
            for n in (n for n in walks if route[n] == r):
                q = rows[n]
                for s in np.unique(q["seg"][q["ok"]]):
                    m = q["ok"] & (q["seg"] == s)
                    own = float(np.angle(np.mean(np.exp(1j * (q["off"][m] - c)))))
                    pp = q["pos"][m]
                    dd = np.hypot(P[:, 0][None] - pp[:, 0][:, None],
                                  P[:, 1][None] - pp[:, 1][:, None])
                    close = (dd < rad).any(axis=0) & (F == q["floor"][m][0])
                    same = close & (np.abs(_wrap(D - q["dir"][m][0])) < np.radians(45.0))
                    for mask, out in ((close, anyd), (same, samed)):
                        if mask.sum() >= MIN_NEAR_STEPS:
                            out.append((own, float(np.angle(np.mean(np.exp(1j * off_tr[mask]))))))
        near[f"{rad:g}"] = {"any_direction": _corr(anyd), "within_45_deg": _corr(samed)}
    res["other_routes_nearby"] = near
    rt = np.array([route[n] for n, s in seg.items() for _ in s])
    d = np.array([dd for s in seg.values() for _, dd, _ in s.values()])
    fits = {}
    for h_max in (1, 2, 3):
        X = np.column_stack([np.ones(len(d))] + [f(h * d) for h in range(1, h_max + 1)
                                                 for f in (np.cos, np.sin)])
        pred = np.zeros(len(d))
        for r in set(rt.tolist()):
            tr = rt != r
            sw = np.sqrt(weights[tr])
            beta = np.linalg.lstsq(X[tr] * sw[:, None], all_off[tr] * sw, rcond=None)[0]
            pred[~tr] = X[~tr] @ beta
        fits[str(h_max)] = float(np.degrees(np.sqrt(np.average((all_off - pred) ** 2,
                                                              weights=weights))))
    res["heading_harmonics_residual_rms_deg"] = fits
    return res


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--radius", type=float, nargs="+", default=[2.0, 4.0, 8.0])
    a = ap.parse_args(argv)
    infos = [i for i in ipin2023.discover(a.data) if ROUTE_RE.search(i.trial_id)]
    walks = training_walks(a.data)
    res = study(walks, a.radius)
    commit = code_revision()["git_commit"]
    res.update({"version": __version__, "commit": commit, "data": str(a.data),
                "inputs": {i.trial_id: file_sha256(i.path) for i in infos}})
    a.out.mkdir(parents=True, exist_ok=True)
    text = json.dumps(res, indent=1) + "\n"
    (a.out / "venue_heading_terms.json").write_text(text, encoding="utf-8")
    print(json.dumps({k: v for k, v in res.items() if k != "inputs"}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
