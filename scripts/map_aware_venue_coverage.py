"""How much of each IPIN 2023 route lies in the walkable space learnt from the other routes
(issue 19, docs/map_aware.md): the measured cause behind the venue ``pf`` method's scores.

For every route, the corridors, width and stairs of the other routes' survey walks
(:func:`pocketnav.venue.walkable.survey_walkable` with their step model) and, for each logfile of
the route, the share of its reference path (the landmark-to-landmark legs sampled every 0.5 m, on
their floor) outside that walkable space.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/map_aware_venue_coverage.py [--data DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from pocketnav.datasets import ipin2023
from pocketnav.venue import prepare
from pocketnav.venue.build import calibrate_pdr, corridor_segments
from pocketnav.venue.walkable import survey_walkable
from pocketnav.walkable.survey import from_corridors

sys.path.insert(0, str(Path(__file__).resolve().parent))
from venue_study import ROUTE, route_of  # noqa: E402


class _Pdr:
    """The step model of the training routes (what a venue built from them uses)."""

    def __init__(self, walks: list) -> None:
        cal = calibrate_pdr(walks)
        self.k, self.off = cal["weinberg_k"], cal["heading_offset_rad"]

    def pdr_for(self, device: str | None) -> tuple[float, float]:
        return self.k, self.off


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    a = ap.parse_args(argv)
    infos = [i for i in ipin2023.discover(a.data) if ROUTE.search(i.trial_id)]
    walks = {i.trial_id: prepare(ipin2023.load(i)) for i in infos}
    out = {}
    for r in sorted({route_of(n) for n in walks}):
        train = [w for n, w in walks.items() if route_of(n) != r]
        seg, sf = corridor_segments(train)
        info = survey_walkable(train, _Pdr(train))  # type: ignore[arg-type]
        floors = sorted({int(f) for w in walks.values() for f in w.landmarks_floor})
        sp = from_corridors(seg, sf, info["width_m"], np.asarray(info["connectors"]).reshape(-1, 5),
                            floors=floors)
        shares = []
        for n, w in walks.items():
            if route_of(n) != r:
                continue
            lm, fl = w.landmarks, w.landmarks_floor
            pts, pf = [], []
            for i in range(len(lm) - 1):
                if fl[i] != fl[i + 1]:
                    continue
                a0, b0 = np.array([lm.x_m[i], lm.y_m[i]]), np.array([lm.x_m[i + 1], lm.y_m[i + 1]])
                s = np.linspace(0, 1, max(2, int(np.hypot(*(b0 - a0)) / 0.5) + 1))[:, None]
                pts.append(a0 + s * (b0 - a0))
                pf.append(np.full(len(s), fl[i]))
            p = np.vstack(pts)
            shares.append(float(1 - sp.is_free(p, np.concatenate(pf)).mean()))
        out[r] = {"width_m": info["width_m"], "n_connectors": len(info["connectors"]) // 2,
                  "outside_share_mean": float(np.mean(shares)), "outside_share": shares}
        print(f"route {r}: width {info['width_m']:.2f} m, {len(info['connectors']) // 2} stairs, "
              f"reference path outside the learnt corridors {100 * np.mean(shares):.0f} %",
              file=sys.stderr)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
