"""The batch's tasks, run on the workers: a recording in, its folder and its table rows out.

Every task catches its recording's failure and returns one error row (``status`` = ``error``,
the message, and the file and line of an :class:`~pocketnav.errors.InputError`); it never raises,
so a bad recording never stops the batch. A recording's folder is built with
:func:`pocketnav.csvio.atomic_dir` and gets its manifest last (:mod:`pocketnav.batch.store`), so a
killed task leaves nothing that passes as complete.

- :func:`run_file`: one logfile or session folder, tracked with the model's methods and evaluated
  (:func:`pocketnav.pipeline.evaluate_run`), or, with a venue, tracked with the venue methods and
  scored like ``ipin-eval``;
- :func:`prepare_sim`, :func:`sim_walk`, :func:`tune_key`, :func:`tuned_model`,
  :func:`eval_walk`, :func:`finish_sim`: one scenario x seed as ``pocketnav demo`` runs it, split
  so that its parts run in parallel: simulate the calibration walk and calibrate on it (or read
  the model), and apart from it simulate each evaluated walk (each walk's draws are its own,
  :mod:`pocketnav.sim.engine`: the sessions are those ``simulate`` writes); then each filter's
  grid search (``ekf``, ``ekf_hb``, ``ekf_tc``: most of a seed's time), then the tuned model,
  then each walk's methods and evaluation, then the recording's folder (``results.json`` with the
  layout of the demo's, and with ``figures`` its report). Each task writes only its own part of
  the recording's scratch folder (and clears it first: a retried task starts clean), which the
  folder task removes.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import traceback
from pathlib import Path
from typing import Any

from pocketnav import __version__
from pocketnav.batch.store import ROWS, note_attempt, write_manifest
from pocketnav.csvio import atomic_dir
from pocketnav.errors import InputError, PocketnavError

__all__ = ["run_file", "prepare_sim", "sim_walk", "tune_key", "tuned_model", "eval_walk", "finish_sim",
           "error_row", "metric_rows", "spec_model"]

STATS = ("rmse_m", "p90_m", "p75_m", "mean_m", "median_m", "ce95_m", "max_m", "n", "fix_share")
VENUE_STATS = ("p75_m", "cep50_m", "cep95_m", "floor_hit")


def error_row(rec: dict[str, Any], exc: BaseException, walk: str = "") -> dict[str, Any]:
    """The one row of a failed recording: the message, the file and the line."""
    file, line = rec["path"], None
    if isinstance(exc, InputError) and exc.path is not None:
        file, line = exc.path, exc.line
    msg = str(exc) if isinstance(exc, PocketnavError) else f"{type(exc).__name__}: {exc}"
    if not isinstance(exc, PocketnavError):
        tb = traceback.extract_tb(exc.__traceback__)
        if tb:
            msg += f" (at {Path(tb[-1].filename).name}:{tb[-1].lineno})"
    return {"recording": rec["name"], "walk": walk, "method": "", "status": "error",
            "error": msg, "file": file, "line": line}


def metric_rows(rec: str, walk: str, metrics: dict[str, Any], methods: list[str],
                evaluation: str) -> list[dict[str, Any]]:
    """The table rows of one evaluated walk (``metrics``: :func:`pocketnav.pipeline.evaluate_run`)."""
    block = "methods" if evaluation == "landmarks" else "methods_vs_truth"
    if block not in metrics:
        raise InputError("evaluation = 'truth' needs a recording with truth (truth.csv)")
    extra = (metrics.get("beyond_paper") or {}).get(block, {})
    rows = []
    for m in methods:
        st = metrics[block].get(m) or extra.get(m)
        if st is None:
            rows.append({"recording": rec, "walk": walk, "method": m, "status": "no-track"})
            continue
        rows.append({"recording": rec, "walk": walk, "method": m, "status": "ok",
                     **{k: st.get(k) for k in STATS}})
    return rows


def _evaluate(session: Any, res: Any) -> dict[str, Any]:
    from pocketnav.fusion.methods import method_names
    from pocketnav.pipeline import evaluate_run, evaluate_tracks

    if all(m in res.tracks for m in method_names(paper=True)):
        return evaluate_run(session, res)  # the layout of evaluate / demo
    return evaluate_tracks(session, res.tracks)


def _finish(folder: Path, tmp_rows: list[dict[str, Any]], key: str) -> None:
    (folder / ROWS).write_text(json.dumps(tmp_rows, indent=1, allow_nan=False) + "\n",
                               encoding="utf-8")
    write_manifest(folder, key)


# ----------------------------------------------------------------------------- one recording


def run_file(rec: dict[str, Any], ctx: dict[str, Any]) -> dict[str, Any]:
    """One logfile or session folder (module docstring); ``{"rows": [...]}``."""
    out = Path(ctx["out"])
    note_attempt(out, rec["name"], ctx["run_id"])
    try:
        with atomic_dir(out / rec["name"], overwrite=True) as tmp:
            rows = (_venue_file if ctx.get("venue") else _model_file)(rec, ctx, tmp)
            _finish(tmp, rows, rec["key"])
    except Exception as exc:  # noqa: BLE001 - the recording's failure is its error row
        return {"rows": [error_row(rec, exc)]}
    return {"rows": rows}


_MODEL: dict[tuple[str, int, int, str | None], Any] = {}
"""This worker process's last model file read by :func:`spec_model`."""


def spec_model(path: str, sha256: str | None) -> Any:
    """The spec's model file, parsed once per worker process while it is the same file: keyed
    by its path, size, modification time (ns) and the SHA-256 the client computed for the task
    keys (``sha256``: a file put in its place with the same size and time, as ``rsync -t`` may,
    is still read again). Only the last file is kept. The tracking code does not change the model
    it is given (``tests/batch/test_overhead.py`` checks a recording tracked after others with
    the kept model against the same recording with a freshly read one)."""
    from pocketnav.model import load_model

    try:
        st = os.stat(path)
    except OSError:
        return load_model(path)  # its error (model file not found) for the error row
    key = (str(path), st.st_size, st.st_mtime_ns, sha256)
    model = _MODEL.get(key)
    if model is None:
        model = load_model(path)
        _MODEL.clear()
        _MODEL[key] = model
    return model


def _model_file(rec: dict[str, Any], ctx: dict[str, Any], tmp: Path) -> list[dict[str, Any]]:
    from pocketnav.fusion.methods import run_config, run_methods
    from pocketnav.pipeline import resolve_fusion, write_tracks
    from pocketnav.readers import load_session

    s = load_session(Path(rec["path"]))
    model = spec_model(ctx["model"], ctx.get("model_sha256")) if ctx.get("model") else None
    fusion = resolve_fusion(model)
    res = run_methods(s, model, list(ctx["methods"]), fusion)
    metrics = _evaluate(s, res)
    metrics.update({"version": __version__, "session": s.name, "notes": res.notes,
                    "config": run_config(fusion),
                    "inputs": {"session": rec["path"], "model": ctx.get("model")}})
    (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    write_tracks(tmp, res, {"session": s.name, "inputs": metrics["inputs"]})
    return metric_rows(rec["name"], s.name, metrics, list(ctx["methods"]), ctx["evaluation"])


def _venue_file(rec: dict[str, Any], ctx: dict[str, Any], tmp: Path) -> list[dict[str, Any]]:
    import numpy as np

    from pocketnav.metrics import competition_score, landmark_errors
    from pocketnav.venue.commands import track_text
    from pocketnav.venue.io import read_recording
    from pocketnav.venue.model import Venue
    from pocketnav.venue.track import track_walk
    from pocketnav.venue.walk import prepare

    venue = Venue.load(Path(ctx["venue"]))
    walk = prepare(read_recording(Path(rec["path"]), venue.frame, ctx.get("ble_locations")))
    lm = walk.landmarks
    rows, scores = [], {}
    for m in ctx["methods"]:
        tr = track_walk(walk, venue, m)
        (tmp / f"track_{m}.csv").write_text(track_text(tr, venue, {
            "pocketnav": __version__, "method": m,
            "inputs": {"recording": rec["path"], "venue": ctx["venue"]}}), encoding="utf-8")
        if lm is None or len(lm) < 2:
            raise InputError("fewer than two landmarks: nothing to score", rec["path"])
        e = landmark_errors(tr.t_s, tr.xy_m, tr.extra["floor"], lm.t_s,
                            np.column_stack([lm.x_m, lm.y_m]), walk.landmarks_floor, skip=1)
        sc = competition_score([e])
        scores[m] = sc
        rows.append({"recording": rec["name"], "walk": rec["name"], "method": m, "status": "ok",
                     "n": sc["n_points"], **{k: sc[k] for k in VENUE_STATS}})
    (tmp / "metrics.json").write_text(json.dumps({"version": __version__, "methods": scores,
                                                  "notes": walk.notes}, indent=2, default=str)
                                      + "\n", encoding="utf-8")
    return rows


# ------------------------------------------------------------------- one scenario x seed


def _work(ctx: dict[str, Any], rec: dict[str, Any]) -> Path:
    return Path(ctx["out"]) / ".batch" / "work" / rec["name"]


def _write_walk(scen: Any, walk: str, seed: int, work: Path) -> Path:
    """One walk of the scenario simulated with the seed into ``work/sessions/<walk>`` (replacing
    what a killed attempt left), as :func:`pocketnav.sim.simulate` writes it."""
    from pocketnav.session import write_session
    from pocketnav.sim import simulate_session

    (work / "sessions").mkdir(parents=True, exist_ok=True)
    return write_session(simulate_session(scen, walk, seed), work / "sessions" / walk,
                         overwrite=True)


def sim_walks(rec: dict[str, Any], ctx: dict[str, Any]) -> list[str]:
    """The walks of a seed simulated by their own :func:`sim_walk` task: with the seed's own model
    (calibrated and tuned on its calibration walk, the long chain), the evaluated ones but the
    calibration walk, which :func:`prepare_sim` simulates with the walks not evaluated; with a
    model of the spec none (:func:`prepare_sim` simulates them all: a short recording's
    simulation is cheaper than one more task)."""
    if ctx.get("model"):
        return []
    return [w for w in rec["walks"] if w != ctx["calibration_walk"]]


def sim_walk(rec: dict[str, Any], ctx: dict[str, Any], walk: str) -> dict[str, Any]:
    """Simulate one evaluated walk of the scenario with the seed into the scratch folder;
    ``{"walk"}`` or ``{"error": row}``."""
    from pocketnav.sim import load_scenario

    try:
        _write_walk(load_scenario(Path(rec["path"])), walk, int(rec["seed"]), _work(ctx, rec))
    except Exception as exc:  # noqa: BLE001 - the recording's failure is its error row
        return {"error": error_row(rec, exc, walk)}
    return {"walk": walk}


def prepare_sim(rec: dict[str, Any], ctx: dict[str, Any]) -> dict[str, Any]:
    """Simulate the calibration walk (and the walks not evaluated: :func:`sim_walks` makes the
    others) and calibrate on it (unless the spec gives a model); ``{"work", "model", ...}`` or
    ``{"rows": [error]}``. With the spec's ``tune``
    (and a walk that :func:`~pocketnav.pipeline.can_tune`) the model is not saved yet: the result carries
    ``"tuning"`` (the calibrated model and :func:`~pocketnav.tuning.tuning_inputs`) for one
    :func:`tune_key` task per filter and :func:`tuned_model`; else the model is saved here."""
    from pocketnav.pipeline import calibrate_and_tune, can_tune
    from pocketnav.session import read_session
    from pocketnav.sim import load_scenario
    from pocketnav.tuning import tuning_inputs

    note_attempt(Path(ctx["out"]), rec["name"], ctx["run_id"])
    work = _work(ctx, rec)
    try:
        work.mkdir(parents=True, exist_ok=True)  # the sim_walk tasks write into it too
        for f in ("model.json", "tuning.json"):
            (work / f).unlink(missing_ok=True)
        scen = load_scenario(Path(rec["path"]))
        walks = list(rec["walks"])
        calib = ctx["calibration_walk"]
        own = not ctx.get("model")
        others = sim_walks(rec, ctx)
        folders = {w: _write_walk(scen, w, int(rec["seed"]), work) for w in scen.path_names
                   if w not in others}
        prep: dict[str, Any] = {
            "work": str(work), "model": str(work / "model.json") if own else ctx["model"],
            "walks": walks, "tuned_on": calib if own and ctx["tune"] else None,
            "sha256": getattr(scen, "sha256", ""), "scenario": scen.name}
        if own:
            session = read_session(folders[calib])
            model, _ = calibrate_and_tune([session], tune=False)  # its calibration half
            for inp in model.inputs:  # the path inside the recording folder
                inp["path"] = f"sessions/{inp['name']}"
            if ctx["tune"] and can_tune(session):
                inputs, reference = tuning_inputs(session, model)
                prep["tuning"] = {"session": session, "model": model, "inputs": inputs,
                                  "reference": reference}
            else:
                _save_model(work, model, None)
        return prep
    except Exception as exc:  # noqa: BLE001 - the recording's failure is its error row
        return {"rows": [error_row(rec, exc)]}


def _save_model(work: Path, model: Any, tuned: dict[str, Any] | None) -> None:
    from pocketnav.model import save_model

    save_model(model, work / "model.json")
    info = {k: r.to_dict() for k, r in tuned.items()} if tuned else None
    (work / "tuning.json").write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")


def tune_key(prep: dict[str, Any], key: str) -> Any:
    """One filter's grid search (:func:`pocketnav.tuning.tune_filter` of ``key`` on the inputs
    :func:`prepare_sim` prepared); None without a tuning, an exception caught in the result."""
    from pocketnav.tuning import tune_filter

    t = prep.get("tuning")
    if t is None:
        return None
    try:
        return tune_filter(t["session"], t["model"], key, inputs=t["inputs"],
                           reference=t["reference"])
    except Exception as exc:  # noqa: BLE001 - reported by tuned_model as the error row
        return exc


def tuned_model(rec: dict[str, Any], prep: dict[str, Any], *tuned: Any) -> dict[str, Any]:
    """The model of :func:`prepare_sim` with every filter's tuning (:func:`tune_key`, in
    ``CONFIG_KEYS`` order), saved as :func:`pocketnav.pipeline.calibrate_and_tune` makes it;
    ``prep`` without its tuning inputs (what :func:`eval_walk` needs)."""
    from pocketnav.fusion.config import CONFIG_KEYS
    from pocketnav.pipeline import apply_tuning

    if "tuning" not in prep:
        return prep
    out = {k: v for k, v in prep.items() if k != "tuning"}
    try:
        for r in tuned:
            if isinstance(r, BaseException):
                raise r
        res = dict(zip(CONFIG_KEYS, tuned, strict=True))
        model = prep["tuning"]["model"]
        apply_tuning(model, res)
        _save_model(Path(prep["work"]), model, res)
    except Exception as exc:  # noqa: BLE001 - the recording's failure is its error row
        return {"rows": [error_row(rec, exc)]}
    return out


def eval_walk(prep: dict[str, Any], sim: dict[str, Any] | None, rec: dict[str, Any], walk: str,
              ctx: dict[str, Any]) -> dict[str, Any]:
    """One simulated walk (``sim``: its :func:`sim_walk`, None for the calibration walk): every
    method, evaluated, written to the scratch folder."""
    from pocketnav.fusion.methods import run_config, run_methods
    from pocketnav.model import load_model
    from pocketnav.pipeline import write_tracks
    from pocketnav.session import read_session

    if "rows" in prep:
        return prep
    if sim is not None and "error" in sim:
        return sim
    try:
        s = read_session(Path(prep["work"]) / "sessions" / walk)
        model = load_model(prep["model"])
        fusion = model.fusion
        res = run_methods(s, model, list(ctx["methods"]), fusion)
        metrics = _evaluate(s, res)
        metrics.update({"version": __version__, "seed": int(rec["seed"]), "session": walk,
                        "notes": res.notes, "config": run_config(fusion)})
        pdir = Path(prep["work"]) / walk
        shutil.rmtree(pdir, ignore_errors=True)  # what a killed attempt left
        pdir.mkdir()
        (pdir / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
        model_ref = "model.json" if prep["tuned_on"] is not None or not ctx.get("model") \
            else ctx["model"]
        write_tracks(pdir, res, {"session": walk, "seed": int(rec["seed"]),
                                 "inputs": {"session": f"sessions/{walk}", "model": model_ref}})
        if ctx["figures"]:
            with open(Path(prep["work"]) / f"{walk}.tracks.pkl", "wb") as fh:
                pickle.dump((res.tracks, res.notes), fh)
        return {"walk": walk,
                "rows": metric_rows(rec["name"], walk, metrics, list(ctx["methods"]),
                                    ctx["evaluation"])}
    except Exception as exc:  # noqa: BLE001 - the recording's failure is its error row
        return {"error": error_row(rec, exc, walk)}


def finish_sim(rec: dict[str, Any], ctx: dict[str, Any], prep: dict[str, Any],
               *walks: dict[str, Any]) -> dict[str, Any]:
    """The recording's folder from its walks (module docstring); ``{"rows": [...]}``."""
    if "rows" in prep:
        shutil.rmtree(_work(ctx, rec), ignore_errors=True)
        return prep
    errs = [w["error"] for w in walks if "error" in w]
    if errs:
        shutil.rmtree(prep["work"], ignore_errors=True)
        return {"rows": errs[:1]}
    out = Path(ctx["out"])
    work = Path(prep["work"])
    try:
        rows = [r for w in walks for r in w["rows"]]
        with atomic_dir(out / rec["name"], overwrite=True) as tmp:
            paths = {}
            for w in walks:
                shutil.copytree(work / w["walk"], tmp / w["walk"])
                paths[w["walk"]] = json.loads((tmp / w["walk"] / "metrics.json").read_text())
            if (work / "model.json").is_file():
                shutil.copyfile(work / "model.json", tmp / "model.json")
            if ctx["keep_sessions"]:
                shutil.copytree(work / "sessions", tmp / "sessions")
            _results(rec, ctx, prep, paths, work, tmp)
            _finish(tmp, rows, rec["key"])
    except Exception as exc:  # noqa: BLE001 - the recording's failure is its error row
        return {"rows": [error_row(rec, exc)]}
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return {"rows": rows}


def _results(rec: dict[str, Any], ctx: dict[str, Any], prep: dict[str, Any],
             paths: dict[str, Any], work: Path, tmp: Path) -> None:
    """``results.json`` with the layout of the demo's (and, with ``figures``, its report)."""
    from pocketnav.fusion.methods import run_config
    from pocketnav.model import load_model
    from pocketnav.report.findings import best_causal, findings, is_paper_replica, shown_methods

    fusion = load_model(prep["model"]).fusion
    tuning = work / "tuning.json"
    results: dict[str, Any] = {
        "paths": paths, "seed": int(rec["seed"]), "version": __version__,
        "scenario": {"file": rec["path"], "name": prep["scenario"], "sha256": prep["sha256"]},
        "config": {**run_config(fusion), "tuned_on": prep["tuned_on"]},
        "tuning": json.loads(tuning.read_text()) if tuning.is_file() else None,
        "inputs": {"calibration": f"sessions/{ctx['calibration_walk']}", "paths": list(paths)},
        "paper_replica": is_paper_replica(prep["sha256"]),
        "best_causal": best_causal(paths),
    }
    if ctx["figures"]:
        from pocketnav.report import METHODS, PathRun, write_report
        from pocketnav.session import read_session
        from pocketnav.sim import load_scenario

        results["findings"] = findings(results, shown_methods(results, METHODS))
        runs: dict[str, Any] = {}
        for p, metrics in paths.items():
            with open(work / f"{p}.tracks.pkl", "rb") as fh:
                tracks, notes = pickle.load(fh)
            runs[p] = PathRun(p, read_session(work / "sessions" / p), tracks, metrics, notes)
        scen = load_scenario(Path(rec["path"]))
        floor = {"outline": list(scen.floor.outline_m),
                 "walls": [list(w.points_m) for w in scen.floor.walls]}
        seed = int(rec["seed"])
        title = (f"pocketnav: the paper's experiment on the simulated replica (seed {seed})"
                 if results["paper_replica"] else
                 f"pocketnav: the paper's methods and pocketnav's on {prep['scenario']} "
                 f"(simulated, seed {seed})")
        write_report(tmp, runs, results, floor, title=title)
    else:
        from pocketnav.report import METHODS

        results["findings"] = findings(results, shown_methods(results, METHODS))
    (tmp / "results.json").write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
