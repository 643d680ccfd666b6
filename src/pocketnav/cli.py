"""The ``pocketnav`` command line: a thin layer over the public functions.

Exit codes: 0 success; 1 a check failed (``validate``) or anything unexpected; 2 bad input, usage
or an output that would replace a file pocketnav did not write (one line on stderr naming the path;
``--debug`` shows the traceback); 130 interrupted (Ctrl-C), with nothing half-written left.
"""

from __future__ import annotations

import gc
import json
import sys
import traceback
from pathlib import Path
from typing import Annotated

import typer

from pocketnav import __version__, cli_tools
from pocketnav.cli_tools import Force
from pocketnav.errors import InputError as PocketnavInputError
from pocketnav.errors import PocketnavError

app = typer.Typer(
    name="pocketnav",
    help="Indoor pedestrian positioning from a pocket phone and a smartwatch.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

_STATE = {"debug": False}



def _version(value: bool) -> None:
    if value:
        typer.echo(f"pocketnav {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version and exit.")] = False,
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks on errors.")] = False,
) -> None:
    """pocketnav: pocket PDR + phone/watch WiFi GMM ranging + EKF."""
    _STATE["debug"] = debug


def load_any_session(path: Path, truth: bool = True):  # noqa: ANN201 - returns a Session
    """Load a session from any registered format (see :mod:`pocketnav.readers`); ``truth=False``
    leaves out its exact truth (a session folder's ``truth/`` is then not read)."""
    from pocketnav.readers import load_session

    return load_session(path, truth=truth)


def load_session_without_truth(path: Path):  # noqa: ANN201 - returns a Session
    """:func:`load_any_session` without the exact truth: ``track``'s read, which never uses it."""
    return load_any_session(path, truth=False)


@app.command()
def info(
    session: Annotated[Path, typer.Argument(help="Session folder (or any registered format), or "
                                            "a venue or model file.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Summarise a session: duration, IMU rate and jitter, WiFi scans, anchors per epoch, and the
    detected pocket (per walking bout when it changes); or what a venue file (as pocketnav venue
    info) or a model file (pocketnav calibrate) holds."""
    if session.is_file() and session.suffix.lower() == ".json":  # a venue or a model file
        from pocketnav.model import PositioningModel, format_model_summary, model_summary
        from pocketnav.venue.source import load_source
        from pocketnav.venue.summary import format_venue_summary, venue_summary

        src = load_source(session)
        if isinstance(src, PositioningModel):
            m = model_summary(src, session)
            typer.echo(json.dumps(m, indent=2) if as_json else format_model_summary(m))
        else:
            v = venue_summary(src, session)
            typer.echo(json.dumps(v, indent=2) if as_json else format_venue_summary(v))
        return
    from pocketnav.info import format_summary
    from pocketnav.pipeline import session_summary

    s = session_summary(load_any_session(session))
    typer.echo(json.dumps(s, indent=2) if as_json else format_summary(s))


def _method_option(value: str | None) -> str | None:
    if value is None:
        return None
    from pocketnav.fusion.methods import method_spec
    from pocketnav.venue.names import METHODS as VENUE_METHODS

    if value not in VENUE_METHODS:
        method_spec(value)  # an InputError (exit 2) naming the methods of the table
    return value


def _methods_help() -> str:
    from pocketnav.fusion.methods import methods_help
    from pocketnav.venue.names import METHODS as VENUE_METHODS

    return ("The method (from the method table): " + methods_help() + "; with --venue: " +
            ", ".join(VENUE_METHODS) + ". Default: ekf-smart, or fused with --venue.")


@app.command()
def track(
    session: Annotated[Path, typer.Argument(help="Session folder or GetSensorData logfile (or any "
                                            "registered format).")],
    model: Annotated[Path | None, typer.Option("--model", help="Positioning model (pocketnav "
                                               "calibrate); needed by every method but imu.")
                     ] = None,
    venue: Annotated[Path | None, typer.Option("--venue", help="A venue (pocketnav venue build): "
                                               "track a real recording in it from its first "
                                               "landmark.")] = None,
    method: Annotated[str | None, typer.Option("--method", help=_methods_help(),
                                               callback=_method_option)] = None,
    out: Annotated[Path, typer.Option("--out", help="Track CSV to write.")] = Path("track.csv"),
    geojson: Annotated[Path | None, typer.Option("--geojson", help="Also write a GeoJSON.")] = None,
    submission: Annotated[Path | None, typer.Option("--submission", help="With --venue: also "
                                                    "write the IPIN submission format "
                                                    "(timestamp,longitude,latitude,floor,"
                                                    "building).")] = None,
    ekf_config: Annotated[Path | None, typer.Option("--ekf-config", help="Filter configurations "
                                                    "replacing the model's: JSON of EkfConfig "
                                                    "values, a results.json / metrics.json config "
                                                    "block or a model file.")] = None,
    steps: Annotated[Path | None, typer.Option("--steps", help="Step-length model (pocketnav "
                                               "calibrate-steps) replacing the model's; with "
                                               "--method imu no --model is needed.")] = None,
    force: Force = False,
) -> None:
    """Compute one method's track on a session and write it as a self-describing CSV."""
    from pocketnav.errors import InputError
    from pocketnav.outputs import check_output_file

    if venue is not None:
        from pocketnav.venue.commands import track_with_venue

        if model is not None or ekf_config is not None or geojson is not None or \
                steps is not None:
            raise InputError("--venue tracks with the venue: --model, --ekf-config, --steps and "
                             "--geojson do not apply (the CSV carries latitude/longitude)")
        check_output_file(out, [session, venue], force)
        if submission is not None:
            check_output_file(submission, [session, venue, out], force)
        tr, notes = track_with_venue(session, venue, method or "fused", out, submission)
        for n in notes:
            typer.echo(f"pocketnav: note: {n}", err=True)
        typer.echo(f"{out}: {len(tr)} estimates at 2 Hz ({method or 'fused'})")
        return
    if submission is not None:
        raise InputError("--submission needs --venue")
    from pocketnav.pipeline import track_session

    method = method or "ekf-smart"
    check_output_file(out, [session, model, ekf_config, steps], force)
    if geojson is not None:
        check_output_file(geojson, [session, model, ekf_config, steps, out], force)
    tr, notes = track_session(session, model, method, out, geojson, ekf_config,
                              load=load_session_without_truth, steps=steps)
    for n in notes:
        typer.echo(f"pocketnav: note: {n}", err=True)
    typer.echo(f"{out}: {len(tr)} epochs, {int(tr.has_fix.sum())} with a position ({method})")


venue_app = typer.Typer(help="Learn a real venue from survey walks.", no_args_is_help=True)
app.add_typer(venue_app, name="venue")


@venue_app.command("build")
def venue_build(
    recordings: Annotated[list[Path], typer.Argument(help="Survey walks: GetSensorData logfiles, "
                                                     "session folders, or folders of them.")],
    out: Annotated[Path, typer.Option("--out", help="Venue file to write.")] = Path("venue.json"),
    references: Annotated[Path | None, typer.Option("--references", help="Map tie points "
                                                    "(references.csv; default: found beside the "
                                                    "logfiles).")] = None,
    ble_locations: Annotated[Path | None, typer.Option("--ble-locations", help="Documented "
                                                       "beacons (BLE_Locations.csv; default: found "
                                                       "beside the logfiles).")] = None,
    force: Force = False,
) -> None:
    """Learn a venue (transmitters, fingerprints, floors, step length, heading, filter settings by
    leave-route-out) from survey walks with landmarks, and write it as one JSON file."""
    from pocketnav.outputs import check_output_file
    from pocketnav.venue.commands import venue_build as build

    check_output_file(out, [*recordings, references, ble_locations], force)
    v, failed = build(recordings, out, references, ble_locations)
    for f in failed:
        typer.echo(f"pocketnav: note: {f['file']}: not read ({f['error']})", err=True)
    for n in v.notes:
        typer.echo(f"pocketnav: note: {n}", err=True)
    ch = v.cv.get("chosen")
    phones = ", ".join(f"{d} {e['weinberg_k']:.3f}" for d, e in sorted(v.per_device.items()))
    typer.echo(f"{out}: {len(v.survey)} survey walks, {len(v.transmitters)} transmitters, floors "
               f"{sorted(v.levels_hpa)}; step-length constant {v.weinberg_k:.3f}"
               + (f" ({phones})" if phones else "")
               + (f"; leave-route-out p75 {ch['p75_m']:.2f} m" if ch else ""))


@venue_app.command("info")
def venue_info(
    venue: Annotated[Path, typer.Argument(help="A venue file (pocketnav venue build).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Summarise a venue: survey, floors, step model, heading, transmitters and documented beacons,
    the fingerprint map, and the filter settings the leave-route-out chose."""
    from pocketnav.venue.model import Venue
    from pocketnav.venue.summary import format_venue_summary, venue_summary

    s = venue_summary(Venue.load(venue), venue)
    typer.echo(json.dumps(s, indent=2) if as_json else format_venue_summary(s))


@app.command("ipin-eval")
def ipin_eval(
    venue: Annotated[Path, typer.Option("--venue", help="The venue (pocketnav venue build).")],
    data: Annotated[Path, typer.Option("--data", help="Folder with logfiles/ (or logfiles).")],
    out: Annotated[Path, typer.Option("--out", help="Output folder (ipin.json, tracks, report).")
                   ] = Path("ipin-eval"),
    report: Annotated[bool, typer.Option("--report/--no-report", help="Also write report.md and "
                                         "figures.")] = True,
    force: Force = False,
) -> None:
    """Track every logfile of a folder with every venue method and score it as the IPIN
    competition does (exit 1 if a trial could not be read)."""
    from pocketnav.ipin_eval import ipin_eval as run
    from pocketnav.outputs import check_output_dir

    check_output_dir(out, [venue, data], force)
    res = run(venue, data, out, force=force, report=report)
    for m, s in res["pooled"].items():
        typer.echo(f"{m:10s} p75 {s['p75_m']:6.2f} m  floor hit {100 * s['floor_hit']:5.1f} %  "
                   f"({s['n_points']} landmarks)")
    typer.echo(f"wrote {out / 'ipin.json'}")
    if any(t.get("error") for t in res["trials"].values()):
        raise typer.Exit(1)


@app.command()
def evaluate(
    session: Annotated[Path, typer.Argument(help="Session with landmark presses.")],
    model: Annotated[Path | None, typer.Option("--model", help="Positioning model (pocketnav "
                                               "calibrate).")] = None,
    out: Annotated[Path, typer.Option("--out", help="Output folder (metrics.json, tracks, report).")
                   ] = Path("evaluation"),
    ekf_config: Annotated[Path | None, typer.Option("--ekf-config", help="Filter configurations "
                                                    "replacing the model's (as for track).")
                          ] = None,
    report: Annotated[bool, typer.Option("--report/--no-report", help="Also write report.html/.md.")
                      ] = True,
    force: Force = False,
    map_aware: Annotated[bool, typer.Option("--map-aware", help="Also the map-aware methods (need "
                                            "the session's floor plan; docs/map_aware.md).")
                         ] = False,
) -> None:
    """Run every method on a session and evaluate them against its landmark reference."""
    from pocketnav.evaluate import evaluate_session, format_metrics
    from pocketnav.outputs import check_output_dir

    check_output_dir(out, [session, model, ekf_config], force, legacy=("metrics.json",))
    metrics = evaluate_session(session, model, out, ekf_config, report=report, load=load_any_session,
                               map_aware=map_aware)
    typer.echo(format_metrics(metrics))
    for n in metrics.get("notes", []):
        typer.echo(f"pocketnav: note: {n}", err=True)
    typer.echo(f"{out / 'metrics.json'}")


@app.command()
def demo(
    out: Annotated[Path, typer.Option("--out", help="Output folder (replaced).")] = Path("pocketnav-demo"),
    seed: Annotated[int | None, typer.Option("--seed", min=0, help="Simulation seed (default: the "
                                             "scenario's).")] = None,
    tune: Annotated[bool, typer.Option("--tune/--no-tune", help="Tune the EKF Q/R on the calibration "
                                       "walk.")] = True,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    scenario: Annotated[Path | None, typer.Option("--scenario", help="Another building's scenario "
                                                  "TOML with a 'calibration' walk (default: the "
                                                  "paper's replica; docs/scenarios.md).")] = None,
    force: Force = False,
    map_aware: Annotated[bool, typer.Option("--map-aware", help="Also run the map-aware methods "
                                            "(particle filter, map matching; docs/map_aware.md)."
                                            )] = False,
) -> None:
    """Replay the paper's experiment on the simulated replica (or another building) and write the
    report."""
    from pocketnav.demo import run_demo

    run_demo(out, seed=seed, scenario_path=scenario, tune=tune, progress=not quiet,
             echo=typer.echo, force=force, map_aware=map_aware)


@app.command()
def calibrate(
    sessions: Annotated[list[Path], typer.Argument(help="Session(s) with ground truth or landmark "
                                                   "presses (e.g. the simulator's calibration walk).")],
    out: Annotated[Path, typer.Option("--out", help="Model file to write (JSON).")] = Path("model.json"),
    window_s: Annotated[float, typer.Option("--window-s", help="Quasi-simultaneous phone/watch "
                                            "pairing window, s.")] = 1.0,
    feature: Annotated[str, typer.Option("--feature", help="GMM distance feature: auto, log10d "
                                         "or d.")] = "auto",
    components: Annotated[int | None, typer.Option("--components", help="GMM components (default: "
                                                   "by BIC).")] = None,
    per_anchor: Annotated[bool, typer.Option("--per-anchor/--no-per-anchor", help="Also fit "
                                             "per-anchor path-loss models.")] = False,
    step_model: Annotated[bool, typer.Option("--step-model/--no-step-model", help="Fit the step "
                                             "model when the sessions have IMU + landmarks.")] = True,
    tune_ekf: Annotated[bool, typer.Option("--tune-ekf/--no-tune-ekf", help="Tune the EKF's Q/R "
                                           "on the first session (needs IMU, WiFi and truth or "
                                           "landmarks) and store it in the model.")] = True,
    steps: Annotated[Path | None, typer.Option("--steps", help="Step-length model (pocketnav "
                                               "calibrate-steps) to store and tune with instead "
                                               "of fitting one.")] = None,
    force: Force = False,
) -> None:
    """Fit the path-loss models, the per-case GMMs, the step model and the EKF's Q/R into a model file."""
    from pocketnav.outputs import check_output_file

    check_output_file(out, [*sessions, steps], force)
    from pocketnav.calibration import CalibrationConfig
    from pocketnav.model import save_model
    from pocketnav.pipeline import calibrate_and_tune

    cfg = CalibrationConfig(window_s=window_s, feature=feature, gmm_components=components,
                            per_anchor=per_anchor, fit_step_model=step_model)
    loaded = [load_any_session(p) for p in sessions]
    model, tuned = calibrate_and_tune(loaded, cfg, tune=tune_ekf, steps=steps)
    if tuned:
        from pocketnav.tuning import edge_advice

        r = tuned["ekf"]
        typer.echo(f"EKF Q/R tuned on {loaded[0].name} against its {r.scored_against}: mean RMSE of "
                   f"ekf-phone/ekf-smart {r.score_m:.2f} m")
        for key, res in tuned.items():
            for line in edge_advice(key, res.at_edge, res.config.to_dict()):
                typer.echo(f"note: {line}")
    elif tune_ekf:
        typer.echo("note: EKF not tuned (the first session needs IMU, WiFi and truth or landmarks); "
                   "track/evaluate will use the filters' default configurations")
    save_model(model, out)
    st = model.fit_stats
    for dev, pl in st.get("pathloss", {}).items():
        typer.echo(f"path loss {dev}: P0 {pl['p0_dbm']:.1f} dBm, alpha {pl['alpha']:.2f}, "
                   f"sigma {pl['sigma_db']:.1f} dB ({pl['n']} measurements)")
    for key, g in st.get("gmm", {}).items():
        typer.echo(f"GMM {key}: {g['n_components']} component(s), feature {g['feature']}, "
                   f"{g['n']} observations, in-sample ranging MAE {g['ranging_in_sample']['mae_m']:.2f} m")
    if model.step_model is not None:
        typer.echo(f"step model: {model.step_model.to_dict()}")
    for note in st.get("notes", []):
        typer.echo(f"note: {note}")
    typer.echo(f"wrote {out}")


@app.command()
def validate(
    data: Annotated[Path, typer.Option("--data", help="Folder holding the datasets, laid out as "
                                       "shared/data (any subset).")] = Path("../shared/data"),
    out: Annotated[Path, typer.Option("--out", help="Report folder to write (replaced "
                                      "atomically).")] = Path("validation-report"),
    jobs: Annotated[int, typer.Option("--jobs", help="Worker processes.")] = 2,
    dataset: Annotated[list[str] | None, typer.Option("--dataset", help="Only this dataset "
                                                      "(repeatable).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace an earlier pocketnav report at "
                                        "OUT (a folder pocketnav did not write is never "
                                        "replaced).")] = False,
) -> None:
    """Run every real-data check on the known datasets found under --data; write OUT/validation.json,
    OUT/report.md and OUT/report.html (exit 1 if a check failed to run)."""
    from pocketnav.validate import format_summary, run_validation

    doc = run_validation(data, out, jobs=jobs, datasets=tuple(dataset) if dataset else None,
                         force=force)
    typer.echo(format_summary(doc))
    typer.echo(f"wrote {out / 'validation.json'}, {out / 'report.md'}, {out / 'report.html'}")
    if any(e["status"] == "error" for e in doc["datasets"].values()):
        raise typer.Exit(1)


@app.command()
def simulate(
    scenario: Annotated[Path, typer.Argument(help="Scenario TOML file (see docs/scenarios.md); "
                                             "'replica' for the packaged paper replica.")],
    out: Annotated[Path, typer.Option("--out", help="Parent folder of the session folders.")],
    seed: Annotated[int | None, typer.Option("--seed", min=0,
                                             help="Seed (default: the scenario's).")] = None,
    force: Annotated[bool, typer.Option("--force", help="Replace session folders that an earlier "
                                        "pocketnav simulate wrote (never other folders).")] = False,
) -> None:
    """Simulate every walk of a scenario: one session folder per walk, with exact truth."""
    from pocketnav.outputs import check_output_dir
    from pocketnav.sim import REPLICA, load_scenario
    from pocketnav.sim import simulate as run_simulation

    sc = load_scenario(REPLICA if str(scenario) == "replica" else scenario)
    if out.exists() and not out.is_dir():
        raise PocketnavInputError("is a file, not a folder: choose another --out", out)
    for name in sc.path_names:
        check_output_dir(out / name, [] if str(scenario) == "replica" else [scenario], force)
    paths = run_simulation(sc, out, seed=seed, overwrite=force)
    for name, folder in paths.items():
        typer.echo(f"{name}: {folder}")


@app.command("calibrate-steps")
def calibrate_steps(
    sessions: Annotated[list[Path], typer.Argument(help="Session(s) with an IMU log and landmark "
                                                   "presses (walks of known length).")],
    out: Annotated[Path, typer.Option("--out", help="Step-model file to write (JSON).")
                   ] = Path("steps.json"),
    force: Force = False,
) -> None:
    """Fit the step-length model S = a * delta_pitch + b from walks of known length."""
    from pocketnav.outputs import check_output_file

    check_output_file(out, sessions, force)
    from pocketnav.csvio import atomic_write_text
    from pocketnav.imu.step_model import fit_step_model_report, step_model_document

    loaded = [load_any_session(p) for p in sessions]
    model, rep = fit_step_model_report(loaded)
    doc = step_model_document(model, rep, [str(p) for p in sessions])
    atomic_write_text(out, json.dumps(doc, indent=2) + "\n")
    typer.echo(f"a = {model.a_m_per_rad:.4f} m/rad, b = {model.b_m:.4f} m from {rep['n_segments']} "
               f"segments ({rep['total_length_m']:.1f} m), RMS residual {rep['rms_residual_m']:.2f} m")
    typer.echo(f"wrote {out}")


# the tools around the tracker (pocketnav.cli_tools): the map, the service, the planner, batches
app.command("view")(cli_tools.view)
app.command()(cli_tools.serve)
app.command()(cli_tools.replay)
app.command()(cli_tools.plan)
app.command()(cli_tools.batch)


def _is_click_usage_error(exc: BaseException) -> bool:
    """A click usage error (bad option value, missing argument), from click itself or from the
    copy of click that newer typer versions vendor as ``typer._click`` (either may raise)."""
    classes: list[type] = []
    for mod in ("click.exceptions", "typer._click.exceptions"):
        try:
            classes.append(__import__(mod, fromlist=["ClickException"]).ClickException)
        except ImportError:
            pass
    return isinstance(exc, tuple(classes))


def _forget_unhandled_interrupt() -> None:
    """Let the interpreter exit with 130 after an interrupt that was handled here.

    A Ctrl-C that lands inside ``eval`` of a string (typer evaluates the commands' string
    annotations) leaves CPython's "unhandled KeyboardInterrupt" flag set even though the
    exception is caught here, and the interpreter then ends by killing itself with SIGINT (the
    parent sees -2, not 130; fault-injection test). Each evaluation of a string starts by clearing
    that flag, so one trivial ``eval`` after the handled interrupt clears it."""
    eval("0")  # noqa: S307 - a constant: only its side effect on the interpreter's flag matters


def _aborted() -> int:
    """Say so and give the interrupt's exit code (130)."""
    print("pocketnav: aborted", file=sys.stderr)
    _forget_unhandled_interrupt()
    return 130


def _interrupted(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while handling a Ctrl-C (numba's import turns a
    KeyboardInterrupt inside it into ``ImportError: numba._devicearray failed to import``)."""
    seen: set[int] = set()
    e: BaseException | None = exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turning pocketnav errors into one line and exit code 2.

    Without ``argv`` (the installed ``pocketnav`` program and ``python -m pocketnav.cli``, whose
    process ends when this returns) the arguments are ``sys.argv[1:]`` and the garbage collector
    is frozen before returning (:func:`gc.freeze`): the interpreter's exit otherwise runs full
    collections over every object the imports made (numba's and SciPy's, some 10^5), about 0.5 s
    of CPU after a warm ``track`` (``benchmarks/first_run_ab.py``). A caller passing ``argv``
    (tests, scripts that go on) keeps its collector as it was."""
    if argv is not None:
        return _main(argv)
    try:
        return _main(sys.argv[1:])
    finally:
        gc.freeze()


def _main(args: list[str]) -> int:
    debug = "--debug" in args
    try:
        rc = app(args=args, prog_name="pocketnav", standalone_mode=False)
    except PocketnavError as exc:
        if debug:
            traceback.print_exc()
        print(f"pocketnav: error: {exc}", file=sys.stderr)
        return 2
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except (typer.Abort, KeyboardInterrupt):
        return _aborted()
    except Exception as exc:  # click usage errors and the unexpected
        if _interrupted(exc):  # a Ctrl-C inside an import that re-raised it as ImportError
            return _aborted()
        if _is_click_usage_error(exc):
            exc.show()  # type: ignore[attr-defined]
            return int(exc.exit_code)  # type: ignore[attr-defined]
        if debug:
            traceback.print_exc()
        print(f"pocketnav: internal error: {type(exc).__name__}: {exc} (rerun with --debug)",
              file=sys.stderr)
        return 1
    if rc == 130:  # click turned the interrupt into its exit code
        print("pocketnav: aborted", file=sys.stderr)
    return rc if isinstance(rc, int) and not isinstance(rc, bool) else 0


if __name__ == "__main__":
    raise SystemExit(main())
