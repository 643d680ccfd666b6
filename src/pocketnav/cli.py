"""The ``pocketnav`` command line: a thin layer over the public functions.

Exit codes: 0 success, 2 bad input or configuration (one line on stderr; ``--debug`` shows the
traceback), 1 anything unexpected.
"""

from __future__ import annotations

import json
import sys
import traceback
from pathlib import Path
from typing import Annotated

import typer

from pocketnav import __version__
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


def load_any_session(path: Path):  # noqa: ANN201 - returns a Session
    """Load a session from any registered format (see :mod:`pocketnav.readers` when present)."""
    try:
        from pocketnav.readers import load_session
    except ImportError:
        from pocketnav.session import read_session as load_session
    return load_session(path)


@app.command()
def info(
    session: Annotated[Path, typer.Argument(help="Session folder (or any registered format).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Summarise a session: duration, IMU rate and jitter, WiFi scans, anchors per epoch."""
    from pocketnav.info import format_summary, summarize

    s = summarize(load_any_session(session))
    typer.echo(json.dumps(s, indent=2) if as_json else format_summary(s))


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app, turning pocketnav errors into one line and exit code 2."""
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    try:
        app(args=args, prog_name="pocketnav", standalone_mode=False)
    except PocketnavError as exc:
        if debug:
            traceback.print_exc()
        print(f"pocketnav: error: {exc}", file=sys.stderr)
        return 2
    except typer.Exit as exc:
        return int(exc.exit_code or 0)
    except (typer.Abort, KeyboardInterrupt):
        print("pocketnav: aborted", file=sys.stderr)
        return 130
    except Exception as exc:  # click usage errors and the unexpected
        import click

        if isinstance(exc, click.exceptions.ClickException):
            exc.show()
            return exc.exit_code
        if debug:
            traceback.print_exc()
        print(f"pocketnav: internal error: {type(exc).__name__}: {exc} (rerun with --debug)",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
