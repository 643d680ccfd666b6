"""The paper's experiment end to end (``pocketnav demo``, ``make demo``).

1. simulate the packaged replica scenario (``pocketnav.sim.REPLICA``): the calibration walk and
   Paths 1-3, each a session folder with exact truth;
2. calibrate on the calibration walk only (:func:`pocketnav.calibration.calibrate`: path-loss models, the
   three GMMs and the step model) and save ``model.json``;
3. tune every filter on the same calibration walk (:mod:`pocketnav.tuning`; steps 2-3 are
   :func:`pocketnav.pipeline.calibrate_and_tune`);
4. run every method of the method table on each path (:func:`pocketnav.fusion.methods.run_methods`);
5. evaluate against the landmark reference (and the exact truth) (:func:`pocketnav.pipeline.evaluate_run`);
6. write ``metrics.json`` and the tracks per path, ``results.json`` (with the best causal method
   beyond the paper, whether the run is the paper's replica, and the report's findings), and the
   report (``report.html`` self-contained, ``report.md`` + ``figures/``) and print Tables 1 and 2.

Nothing from the evaluation paths is used for calibration or tuning.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pocketnav import __version__
from pocketnav.csvio import atomic_dir
from pocketnav.errors import InputError
from pocketnav.outputs import check_output_dir


class Progress:
    """A minimal progress bar on stderr (one line per step with elapsed time; silent if disabled)."""

    def __init__(self, total: int, enabled: bool = True, stream: Any = None) -> None:
        self.total, self.done, self.enabled = total, 0, enabled
        self.stream = sys.stderr if stream is None else stream
        self.t0 = time.perf_counter()
        self._t = self.t0

    def step(self, what: str) -> None:
        now = time.perf_counter()
        self.done += 1
        if self.enabled:
            w = 24
            fill = int(w * self.done / self.total)
            bar = "#" * fill + "." * (w - fill)
            print(f"[{bar}] {self.done}/{self.total} {what} ({now - self._t:.1f} s, total "
                  f"{now - self.t0:.1f} s)", file=self.stream, flush=True)
        self._t = now


def floor_of(scenario: Any) -> dict[str, Any] | None:
    """Floor plan of a simulator scenario as the report's ``{"outline", "walls"}`` mapping."""
    fl = getattr(scenario, "floor", None)
    if fl is None:
        return None
    return {"outline": list(getattr(fl, "outline_m", ())),
            "walls": [list(w.points_m) for w in getattr(fl, "walls", ())]}


def run_demo(out_dir: str | Path = "pocketnav-demo", seed: int | None = None,
             scenario_path: str | Path | None = None, tune: bool = True, progress: bool = True,
             echo: Callable[[str], None] | None = print, force: bool = False,
             map_aware: bool = False) -> dict[str, Any]:
    """Run the experiment (see the module docstring) into ``out_dir``; return ``results.json``'s dict
    plus ``elapsed_s`` (the wall time, kept out of the file so that the same inputs give the same
    bytes).

    Parameters
    ----------
    out_dir : path
        Output folder, written atomically; an existing one is replaced only if pocketnav wrote it
        and ``force`` is given (:mod:`pocketnav.outputs`).
    seed : int, optional
        Simulation seed (default: the scenario's own seed).
    scenario_path : path, optional
        Another building's scenario file (default the packaged replica): its walk named
        ``calibration`` calibrates and tunes, every other walk is evaluated.
    tune : bool
        Tune the EKF's Q/R on the calibration walk (else :class:`EkfConfig` defaults).
    progress : bool
        Print the progress bar on stderr.
    echo : callable or None
        Where the tables go (default ``print``).
    map_aware : bool
        Also run the map-aware methods (the particle filter and map matching in the scenario's
        floor plan, ``docs/map_aware.md``); off by default, so the default demo's tables and
        time stay as they were.
    """
    from pocketnav.fusion.methods import TABLE, map_free_names, run_config, run_methods
    from pocketnav.model import save_model
    from pocketnav.pipeline import calibrate_and_tune, evaluate_run, write_tracks
    from pocketnav.report import METHODS, PathRun, format_tables, write_report
    from pocketnav.report.figures import _plt
    from pocketnav.report.findings import best_causal, findings, is_paper_replica, shown_methods
    from pocketnav.session import read_session
    from pocketnav.sim import REPLICA, load_scenario, simulate

    _plt()  # fail before simulating when matplotlib is missing
    out_dir = Path(out_dir)
    check_output_dir(out_dir, [scenario_path], force, legacy=("results.json",))
    scen_file = Path(scenario_path) if scenario_path is not None else REPLICA
    scenario = load_scenario(scen_file)
    seed_used = int(scenario.seed if seed is None else seed)
    n_eval = len([p for p in scenario.path_names if p != "calibration"])
    bar = Progress(4 + n_eval, progress)
    t_start = time.perf_counter()
    with atomic_dir(out_dir, overwrite=True) as tmp:
        folders = simulate(scenario, tmp / "sessions", seed=seed_used)
        bar.step("simulate")
        sessions = {name: read_session(p) for name, p in folders.items()}
        if "calibration" not in sessions:
            raise InputError(f"scenario {scen_file} has no 'calibration' walk")
        eval_names = [n for n in sessions if n != "calibration"]
        calib = sessions["calibration"]
        model, tuned = calibrate_and_tune([calib], tune=tune)
        for inp in model.inputs:  # the path inside the output folder, not the temporary one
            inp["path"] = f"sessions/{inp['name']}"
        bar.step("calibrate")
        fusion = model.fusion  # tuned above (also stored in the model file), else the defaults
        tuning_info = {k: r.to_dict() for k, r in tuned.items()} if tuned else None
        save_model(model, tmp / "model.json")
        bar.step("tune EKF")
        runs: dict[str, PathRun] = {}
        paths_out: dict[str, Any] = {}
        for name in eval_names:
            s = sessions[name]
            res = run_methods(s, model, list(TABLE) if map_aware else list(map_free_names()),
                              fusion)
            metrics = evaluate_run(s, res)
            metrics.update({"version": __version__, "seed": seed_used, "session": name,
                            "notes": res.notes, "config": run_config(fusion)})
            pdir = tmp / name
            pdir.mkdir()
            (pdir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
            write_tracks(pdir, res, {"session": name, "seed": seed_used,
                                     "inputs": {"session": f"sessions/{name}", "model": "model.json"}})
            runs[name] = PathRun(name, s, res.tracks, metrics, res.notes)
            paths_out[name] = metrics
            bar.step(name)
        results: dict[str, Any] = {
            "paths": paths_out, "seed": seed_used, "version": __version__,
            "scenario": {"file": str(scen_file), "name": scenario.name,
                         "sha256": getattr(scenario, "sha256", "")},
            "config": {**run_config(fusion), "tuned_on": "calibration" if tuned else None},
            "tuning": tuning_info,
            "inputs": {"calibration": "sessions/calibration", "paths": eval_names},
            "paper_replica": is_paper_replica(getattr(scenario, "sha256", "")),
            "best_causal": best_causal(paths_out),
        }
        results["findings"] = findings(results, shown_methods(results, METHODS))
        title = (f"pocketnav: the paper's experiment on the simulated replica (seed {seed_used})"
                 if results["paper_replica"] else
                 f"pocketnav: the paper's methods and pocketnav's on {scenario.name} (simulated, "
                 f"seed {seed_used})")
        write_report(tmp, runs, results, floor_of(scenario), title=title)
        # no wall time in the file: the same inputs give the same bytes (it is in the return value)
        (tmp / "results.json").write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
        results["elapsed_s"] = time.perf_counter() - t_start
        bar.step("report")
    if echo is not None:
        echo(format_tables(results))
        echo(f"\nreport: {out_dir / 'report.html'}  ({results['elapsed_s']:.1f} s)")
    return results
