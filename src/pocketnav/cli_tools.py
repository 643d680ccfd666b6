"""The ``pocketnav`` commands of the tools around the tracker: the interactive map (``view``), the
positioning service (``serve``, ``replay``), the deployment planner (``plan``) and batch runs
(``batch``). They are plain functions here; :mod:`pocketnav.cli` registers them on its app (so
this module never imports it back) and turns their errors into exit codes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

Force = Annotated[bool, typer.Option("--force", help="Replace an earlier pocketnav output at OUT (a "
                                     "file or folder pocketnav did not write is never replaced; "
                                     "docs: the output rule).")]
"""The ``--force`` option of the commands writing one output (validate and simulate say their own);
:mod:`pocketnav.cli` uses it too."""


def view(
    run_dir: Annotated[Path, typer.Argument(help="A pocketnav demo output folder (results.json) or "
                                            "a pocketnav ipin-eval output folder (ipin.json).")],
    out: Annotated[Path, typer.Option("--out", help="The HTML file to write (self-contained: "
                                      "opens offline).")] = Path("view.html"),
    venue: Annotated[Path | None, typer.Option("--venue", help="The venue file of an ipin-eval "
                                               "output (default: the one its ipin.json names).")
                     ] = None,
    force: Force = False,
) -> None:
    """Write an interactive map of a run: floor plan, tracks, time slider, landmark errors."""
    from pocketnav.view import write_view

    info = write_view(run_dir, out, force, venue)
    typer.echo(f"{info['kind']}: {info['trials']} trial(s), {info['bytes'] / 1e6:.1f} MB")
    typer.echo(f"wrote {out}")


def serve(
    venue: Annotated[Path, typer.Option("--venue", help="A learnt venue (pocketnav venue build) "
                                        "or a calibrated model (model.json).")],
    host: Annotated[str, typer.Option("--host", help="Address to bind (localhost by default).")
                    ] = "127.0.0.1",
    port: Annotated[int, typer.Option("--port", help="TCP port.")] = 8750,
    state_dir: Annotated[Path | None, typer.Option(
        "--state-dir", help="Checkpoint every session here after each batch; a restart on the "
        "same folder resumes them.")] = None,
) -> None:
    """Serve live positioning sessions over HTTP (docs/service.md)."""
    import uvicorn

    from pocketnav.service import create_app

    application = create_app(venue, state_dir)
    typer.echo(f"pocketnav serve: {venue} on http://{host}:{port} "
               f"({len(application.state.store.sessions)} sessions resumed)")
    uvicorn.run(application, host=host, port=port, log_level="warning")


def replay(
    logfile: Annotated[Path, typer.Argument(help="A GetSensorData logfile to play.")],
    to: Annotated[str, typer.Option("--to", help="The service, e.g. http://127.0.0.1:8750.")],
    speed: Annotated[float, typer.Option("--speed", help="Times real time (0: as fast as the "
                                         "service answers).")] = 10.0,
    batch_s: Annotated[float, typer.Option("--batch-s", help="Seconds of data per batch.")
                       ] = 1.0,
    method: Annotated[str | None, typer.Option("--method", help="The session's method (default: "
                                               "the service's).")] = None,
) -> None:
    """Play a recorded logfile into a running positioning service."""
    from pocketnav.service.replay import replay as run_replay

    res = run_replay(logfile, to, speed, batch_s, method)
    lat = sorted(res.latency_s)
    p99 = lat[min(len(lat) - 1, int(0.99 * len(lat)))] if lat else float("nan")
    est = res.final.get("estimate") or {}
    typer.echo(f"session {res.session}: {res.posted} batches, {len(res.errors)} errors, p99 "
               f"round trip {p99 * 1000:.1f} ms; final estimate t={est.get('t_s')} "
               f"x={est.get('x_m')} y={est.get('y_m')} floor={est.get('floor')}")
    for e in res.errors[:5]:
        typer.echo(f"  {e}", err=True)
    if res.errors:
        raise typer.Exit(1)




def plan(
    building: Annotated[str, typer.Argument(help="Scenario TOML, venue JSON (from 'venue build') "
                                            "or 'replica'.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder (plan.json, maps_floor<L>.npz, "
                                      "figures/).")],
    receivers: Annotated[str, typer.Option("--receivers", help="Receiver set: 'phone' or "
                                           "'phone,watch'.")] = "phone",
    resolution: Annotated[float, typer.Option("--resolution", help="Grid cell size, m.")] = 1.0,
    add: Annotated[int, typer.Option("--add", min=0, help="Place this many more transmitters.")] = 0,
    candidates: Annotated[str, typer.Option("--candidates", help="'grid' (points along the walls) "
                                            "or a file of 'x_m,y_m[,floor]' lines.")] = "grid",
    objective: Annotated[str, typer.Option("--objective", help="mean | p90 (position bound over "
                                           "the walkable area) | uncovered (area with < 3 heard)."
                                           )] = "mean",
    spacing: Annotated[float, typer.Option("--spacing", help="Grid candidates' spacing, m.")] = 2.0,
    floor: Annotated[int | None, typer.Option("--floor", help="Floor to place on (default the "
                                              "first).")] = None,
    out_of_bounds: Annotated[list[str] | None, typer.Option(
        "--out-of-bounds", help="A room marked out of bounds, 'x0,y0,x1,y1' m (repeatable).")] = None,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip the figures.")] = False,
    force: Force = False,
    over: Annotated[str, typer.Option("--over", help="Placement objective over the 'floor' "
                                      "(walkable area) or the building's 'walks'.")] = "floor",
    exchange: Annotated[bool, typer.Option("--exchange", help="After the greedy placement, swap "
                                           "chosen transmitters while that helps.")] = False,
) -> None:
    """Deployment planner: accuracy maps of a building's transmitters, and where to add more."""
    from pocketnav.plan.run import parse_rect, run_plan

    rects = tuple(parse_rect(r) for r in (out_of_bounds or []))
    res = run_plan(building, out, tuple(r.strip() for r in receivers.split(",") if r.strip()),
                   resolution, add, candidates, objective, spacing, floor, rects,
                   not no_figures, force, over, exchange)
    for lv, f in res["floors"].items():
        s = f["per_set"][f["objective_set"]]
        typer.echo(f"floor {lv} ({f['objective_set']}): mean heard {s['mean_heard']}, >= 3 heard "
                   f"{s['ge3_share']}, position bound mean {s['crlb_mean_m']} m, p90 "
                   f"{s['crlb_p90_m']} m, uncovered {s['uncovered_m2']} m2")
    if res["placement"]:
        pl = res["placement"]
        typer.echo(f"added {len(pl['added'])}: {pl['objective']} "
                   + " -> ".join(f"{v:.3g}" for v in pl["objective_curve"]))
        if pl["exchange"]:
            ex = pl["exchange"]
            typer.echo(f"exchange: {len(ex['swaps'])} swaps, {ex['objective_greedy']:.3g} -> "
                       f"{ex['objective']:.3g}")
    typer.echo(f"wrote {out}")




def batch(
    spec: Annotated[Path, typer.Argument(help="Batch spec (TOML, docs/batch.md): the inputs, the "
                                         "model or venue, the methods and the evaluation.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder; a folder of an earlier run "
                                      "of the same spec is continued (complete recordings are "
                                      "not run again).")],
    scheduler: Annotated[str, typer.Option("--scheduler", help="'local' (a LocalCluster) or a "
                                           "Dask scheduler address tcp://HOST:PORT.")] = "local",
    workers: Annotated[int, typer.Option("--workers", help="LocalCluster worker processes.")] = 2,
    force: Annotated[bool, typer.Option("--force", help="Replace an OUT holding a batch of "
                                        "another spec (a folder pocketnav did not write is "
                                        "never replaced).")] = False,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress line.")] = False,
) -> None:
    """Run many recordings as tasks on Dask: OUT/table.csv (recording x method), OUT/summary.csv,
    OUT/report.md, OUT/<recording>/ (exit 1 if a recording failed)."""
    from pocketnav.batch import format_summary, run_batch

    doc = run_batch(spec, out, scheduler=scheduler, workers=workers, force=force,
                    progress=not no_progress)
    typer.echo(format_summary(doc))
    typer.echo(f"wrote {out / 'table.csv'}, {out / 'summary.csv'}, {out / 'report.md'}")
    if doc["counts"]["failed"]:
        raise typer.Exit(1)
