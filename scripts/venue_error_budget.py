"""Error budget of the venue dead reckoning (issue 12): how much of the leave-route-out p75 comes
from the step length (scale), from the heading and from the start, measured by oracles.

For every route (all its repetitions together) a venue is learnt from the other routes only, with
fixed settings (no radio, no corridors; building-direction gate ``--hde-deg``), as
``pocketnav.venue.build.venue_from`` makes it. Every walk of the left-out route is then tracked with
``pdr`` and ``pdr-hde`` after replacing one component of its steps by the value its own landmarks
imply (an **oracle**: it reads the scored walk's landmarks, so it is a measurement, never a method):

``scale-walk``   one step-length factor per walk: total landmark path / total step length;
``scale-seg``    one factor per landmark-to-landmark segment (step length exact per segment);
``head-walk``    one heading rotation per walk (the walk's own heading offset: the start bias);
``head-seg``     one rotation per segment (the dead-reckoned displacement along the segment);
``both-seg``     both per segment (what is left: the press timing and the filter).

    OMP_NUM_THREADS=1 .venv/bin/python scripts/venue_error_budget.py --out OUT [--hde-deg 35]
        [--no-stairs] [--heading-tau 5] [--heading-gyro 1] [--heading-noise 2 2.5]
        [--arbiter-steps N] [--own-path-gate M]

``--no-stairs`` sets each fold venue's stair factor to 1 (the step model without stair steps).
``--heading-tau S`` gives each fold venue the step heading blend of time constant ``S`` s (the yaw
with the gyro about gravity, :meth:`pocketnav.venue.walk.Walk.step_heading`; a fixed setting, not
the leave-route-out's choice); the oracles then correct the blended heading.
``--heading-gyro DPS`` gives each fold venue the gyro step heading with bias threshold ``DPS``
deg/s (:func:`pocketnav.imu.handheld.gyro_heading`), a fixed setting as well.
``--heading-noise B H`` sets the filter's heading-bias random walk to ``B`` deg per step and the
building-direction sigma to ``H`` deg (``pocketnav.venue.build.with_heading_noise``; default the
filter's 0.5 and 5 deg), a fixed setting as well.
``--arbiter-steps N`` gives the gyro heading's arbiter (:func:`pocketnav.venue.steps.arbitrate_heading`)
a half-life of ``N`` straight steps (0: the hand-over alone, the venues before the arbiter).
``--own-path-gate M`` tracks the ``pdr-hde`` rows with the walk's own path as well, matched within
``M`` m (``VenueEkfParams.own_path_gate_m``: the ``fused`` filter without radio), a fixed setting.

writes ``OUT/venue_error_budget.json`` (per route and pooled p75, version, commit, settings, input
SHA-256) and ``OUT/venue_error_budget.md`` (the table of docs/real_venue.md).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav import __version__
from pocketnav.csvio import file_sha256
from pocketnav.datasets import ipin2023
from pocketnav.fusion.venue_ekf import VenueEkfParams
from pocketnav.metrics import competition_score
from pocketnav.validate import code_revision
from pocketnav.venue import prepare
from pocketnav.venue.build import score_walk, venue_from, with_heading_noise
from pocketnav.venue.model import Venue
from pocketnav.venue.steps import step_headings
from pocketnav.venue.track import method_params, start_of, track_events
from pocketnav.venue.walk import Walk

ROUTE_RE = __import__("re").compile(r"TrainingTrial(\d+)_")
VARIANTS = ("base", "scale-walk", "scale-seg", "head-walk", "head-seg", "both-seg")


def by_route(names: Iterable[str]) -> dict[str, list[str]]:
    """The IPIN 2023 training logfile stems ``names`` by route (``TrainingTrialNN``), in order;
    a name without a route is left out."""
    out: dict[str, list[str]] = {}
    for n in names:
        m = ROUTE_RE.search(n)
        if m:
            out.setdefault(m.group(1), []).append(n)
    return out


def training_walks(root: Path) -> dict[str, Walk]:
    """The prepared walks of the IPIN 2023 training logfiles under ``root``, by logfile stem
    (the venue studies' inputs)."""
    return {i.trial_id: prepare(ipin2023.load(i)) for i in ipin2023.discover(root)
            if ROUTE_RE.search(i.trial_id)}


def _segments(walk: Walk, venue: Venue, directions: bool = True
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per step: its segment index (-1 outside the presses); per segment: the landmark vector
    (complex) and the dead-reckoned displacement ``sum L exp(i psi)`` and path ``sum L``."""
    lm = walk.landmarks
    assert lm is not None
    length, psi = _step_model(walk, venue, directions)
    seg = np.searchsorted(lm.t_s, walk.steps_t_s, side="left") - 1
    seg[(seg < 0) | (seg >= len(lm) - 1)] = -1
    n = len(lm) - 1
    ok = seg >= 0
    disp = np.zeros(n, complex)
    np.add.at(disp, seg[ok], length[ok] * np.exp(1j * psi[ok]))
    path = np.bincount(seg[ok], weights=length[ok], minlength=n)[:n]
    truth = np.diff(lm.x_m) + 1j * np.diff(lm.y_m)
    return seg, truth, disp, path


def _step_model(walk: Walk, venue: Venue, directions: bool = True
                ) -> tuple[np.ndarray, np.ndarray]:
    """Step lengths and headings as a track that measures the building's ``directions`` (or
    not) takes them: the venue's step model, the headings of the steps after the start
    arbitrated (:func:`pocketnav.venue.steps.step_headings`)."""
    _, length, psi = walk.steps_with(*venue.pdr_for(walk.device), venue.stair_factor,
                                     venue.heading_tau_s, venue.heading_gyro_dps)
    after = walk.steps_t_s > start_of(walk)[0]
    psi = psi.copy()
    psi[after] = step_headings(walk, venue, after, psi, directions)
    return length, psi


def oracle(walk: Walk, venue: Venue, variant: str, directions: bool = True) -> Walk:
    """The walk with one component of its steps replaced by its landmarks' value (module
    docstring)."""
    if variant == "base" or walk.step_yaw_rad is None:
        return walk
    seg, truth, disp, path = _segments(walk, venue, directions)
    scale = np.ones(len(seg))
    turn = np.zeros(len(seg))
    ok = seg >= 0
    useful = (np.abs(truth) > 0.5) & (path > 0)
    if variant == "scale-walk":
        scale[ok] = np.abs(truth[useful]).sum() / path[useful].sum()
    elif variant == "head-walk":
        turn[ok] = np.angle(np.sum(truth[useful] * np.conj(disp[useful])))
    else:
        f = np.where(useful, truth / np.where(useful, disp, 1.0), 1.0)
        if variant in ("scale-seg", "both-seg"):
            s = np.where(useful, np.abs(truth) / np.where(path > 0, path, 1.0), 1.0)
            scale[ok] = (np.abs(f) if variant == "both-seg" else s)[seg[ok]]
        if variant in ("head-seg", "both-seg"):
            turn[ok] = np.angle(f)[seg[ok]]
    key = (venue.heading_tau_s, venue.heading_gyro_dps)
    # the heading the track takes (arbitrated), corrected; the arbiter's two candidates both
    # that, so that it takes it as it is
    h = _step_model(walk, venue, directions)[1] - venue.pdr_for(walk.device)[1] + turn
    head = {key: h} if max(key) > 0 else {}
    only = {float(key[1]): h} if key[1] > 0 else {}
    return replace(walk, weinberg=walk.weinberg * scale, step_yaw_rad=walk.step_yaw_rad + turn,
                   _vectors=walk._vectors, _headings=head, _gyro_only=only)


def _track(walk: Walk, venue: Venue, method: str, own_path_gate_m: float) -> dict[str, Any]:
    """``method``'s event track; ``pdr-hde`` with the own path as well when its gate is > 0."""
    if method != "pdr-hde" or own_path_gate_m <= 0:
        return track_events(walk, venue, method, maps={})
    # the fused filter with pdr-hde's settings and the own path: no map, so no radio fix
    prm = replace(method_params(venue.params, method), own_path_gate_m=own_path_gate_m)
    return track_events(walk, venue, "fused", maps={}, params=prm)


def study(walks: dict[str, Walk], frame: Any, hde_deg: float,
          log: Callable[[str], None] = lambda s: None, stairs: bool = True,
          heading_tau_s: float = 0.0, heading_noise_deg: Sequence[float] = (0.5, 5.0),
          heading_gyro_dps: float = 0.0, arbiter_steps: float | None = None,
          own_path_gate_m: float = 0.0) -> dict[str, Any]:
    routes = by_route(walks)
    params = replace(with_heading_noise(VenueEkfParams(), heading_noise_deg),
                     fix_sigma_m=float("inf"),
                     hde_gate_rad=float(np.radians(hde_deg)))
    errs: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for r, names in sorted(routes.items()):
        train = [w for n, w in walks.items() if n not in names and ROUTE_RE.search(n)]
        v = venue_from(train, {"wifi": 4.0}, 4, params, frame, heading_tau_s=heading_tau_s,
                       heading_gyro_dps=heading_gyro_dps)
        if arbiter_steps is not None:
            v = replace(v, heading_arbiter_steps=float(arbiter_steps))
        if not stairs:
            v = replace(v, stair_factor=1.0)
        for n in names:
            for var, method in product(VARIANTS, ("pdr", "pdr-hde")):
                # the heading each method takes (pdr's without the arbiter), corrected
                w = oracle(walks[n], v, var, directions=method != "pdr")
                ev = _track(w, v, method, own_path_gate_m)
                errs.setdefault(r, {}).setdefault(f"{method} {var}", []).append(
                    score_walk(w, ev))
        log(f"route {r}: " + ", ".join(f"{k} {competition_score(e)['p75_m']:.2f}"
                                       for k, e in errs[r].items() if k.startswith("pdr-hde")))
    keys = [f"{m} {v}" for m in ("pdr", "pdr-hde") for v in VARIANTS]
    per_route = {r: {k: competition_score(d[k])["p75_m"] for k in keys} for r, d in errs.items()}
    pooled = {k: competition_score([e for d in errs.values() for e in d[k]])["p75_m"]
              for k in keys}
    return {"per_route": per_route, "pooled": pooled, "columns": keys}


def markdown(res: dict[str, Any]) -> str:
    out = []
    for m in ("pdr", "pdr-hde"):
        out += [f"| route ({m}) | " + " | ".join(VARIANTS) + " |", "|---|" + "---|" * len(VARIANTS)]
        rows = sorted(res["per_route"].items()) + [("**pooled**", res["pooled"])]
        for r, d in rows:
            out.append(f"| {r} | " + " | ".join(f"{d[f'{m} {v}']:.2f}" for v in VARIANTS) + " |")
        out.append("")
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data/ipin2023"))
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--hde-deg", type=float, default=35.0)
    ap.add_argument("--no-stairs", action="store_true", help="stair factor 1 in every fold")
    ap.add_argument("--heading-tau", type=float, default=0.0,
                    help="fixed step heading blend time constant, s (0 = the yaw alone)")
    ap.add_argument("--heading-gyro", type=float, default=0.0, metavar="DPS",
                    help="fixed gyro step heading with this bias threshold, deg/s (0 = off)")
    ap.add_argument("--heading-noise", type=float, nargs=2, default=(0.5, 5.0),
                    metavar=("BIAS_DEG", "HDE_DEG"),
                    help="heading-bias random walk per step and building-direction sigma, deg")
    ap.add_argument("--arbiter-steps", type=float, default=None, metavar="N",
                    help="the gyro heading's arbiter half-life in straight steps (0 = the "
                         "hand-over alone; default: the venue's, "
                         "pocketnav.venue.steps.ARBITER_HALF_LIFE_STEPS)")
    ap.add_argument("--own-path-gate", type=float, default=0.0, metavar="M",
                    help="track pdr-hde with the walk's own path within M m as well (0 = off)")
    a = ap.parse_args(argv)
    infos = [i for i in ipin2023.discover(a.data) if ROUTE_RE.search(i.trial_id)]
    walks = training_walks(a.data)
    res = study(walks, ipin2023.site_frame(a.data), a.hde_deg, log=print, stairs=not a.no_stairs,
                heading_tau_s=a.heading_tau, heading_noise_deg=a.heading_noise,
                heading_gyro_dps=a.heading_gyro, arbiter_steps=a.arbiter_steps,
                own_path_gate_m=a.own_path_gate)
    commit = code_revision()["git_commit"]
    res.update({"version": __version__, "commit": commit, "hde_deg": a.hde_deg,
                "heading_tau_s": a.heading_tau, "heading_gyro_dps": a.heading_gyro,
                "heading_noise_deg": list(a.heading_noise), "arbiter_steps": a.arbiter_steps,
                "own_path_gate_m": a.own_path_gate,
                "stair_factor": "1 (--no-stairs)" if a.no_stairs else "fitted",
                "data": str(a.data), "inputs": {i.trial_id: file_sha256(i.path) for i in infos}})
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "venue_error_budget.json").write_text(json.dumps(res, indent=1) + "\n",
                                                   encoding="utf-8")
    md = markdown(res)
    (a.out / "venue_error_budget.md").write_text(md, encoding="utf-8")
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
