"""The one output rule of every command: never lose a user's file.

- An output **folder** is created new (or an empty folder is used); an existing one is replaced only
  if pocketnav wrote it (its marker file :data:`MARKER`, which :func:`pocketnav.csvio.atomic_dir`
  puts in every folder it writes, or a result file of an older pocketnav) **and** ``--force`` is
  given. A folder pocketnav did not write is never replaced, with or without ``--force``.
- An output **file** replaces an earlier pocketnav output of the same kind silently (a track CSV
  starts with ``# pocketnav:``; a model or step-model file names its pocketnav format); any other
  existing file is replaced only with ``--force``.
- An output never lands on an input file, inside an input session folder, or around one (an output
  folder that contains an input), whatever ``--force`` says.
- A regular file is never turned into a folder, nor a folder into a file.

Each check raises :class:`~pocketnav.errors.InputError` naming the path and what to do (exit 2).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

from pocketnav.errors import InputError

MARKER = ".pocketnav-output"
"""File that marks a folder as written by pocketnav (its content: the pocketnav version)."""

FILE_SIGNATURES = ("# pocketnav:", '"format": "pocketnav-model"', '"format": "pocketnav-venue"',
                   '"format": "pocketnav-step-model"', '"coordinates": "local floor frame x_m',
                   '"coordinates": "WGS84 lon/lat (RFC 7946)"',
                   '<meta name="generator" content="pocketnav view">')
"""Text found in the first or last KiB of the files pocketnav writes (track CSV, model file, venue
file, step-model file, track GeoJSON, the map page of ``pocketnav view``)."""


def _resolved(paths: Iterable[str | Path | None]) -> list[Path]:
    return [Path(p).resolve() for p in paths if p is not None]


def _within(a: Path, b: Path) -> bool:
    """``a`` is ``b`` or lies below it."""
    return a == b or b in a.parents


def _check_inputs(out: Path, inputs: Sequence[Path], folder: bool) -> None:
    for inp in inputs:
        if out == inp or (inp.is_dir() and _within(out, inp)):
            raise InputError(f"the output would land on or inside the input {inp}: choose an --out "
                             "outside the inputs", out)
        if folder and _within(inp, out):
            raise InputError(f"the output folder contains the input {inp}: replacing it would "
                             "delete the input; choose another --out", out)


def written_by_pocketnav(path: str | Path, legacy: Sequence[str] = ()) -> bool:
    """Whether pocketnav wrote ``path``: a folder with :data:`MARKER` (or one of the ``legacy``
    result files of older versions), or a file whose first KiB carries a pocketnav signature."""
    p = Path(path)
    if p.is_dir():
        return (p / MARKER).is_file() or any((p / name).is_file() for name in legacy)
    try:
        with open(p, "rb") as fh:
            head = fh.read(1024)
            fh.seek(max(0, fh.seek(0, 2) - 1024))
            tail = fh.read(1024)
    except OSError:
        return False
    text = (head + b"\n" + tail).decode("utf-8", errors="replace")
    return any(sig in text for sig in FILE_SIGNATURES)


def check_output_dir(out: str | Path, inputs: Iterable[str | Path | None] = (),
                     force: bool = False, legacy: Sequence[str] = ()) -> Path:
    """Apply the rule (module docstring) to an output folder before anything is computed."""
    p = Path(out)
    r = p.resolve()
    _check_inputs(r, _resolved(inputs), folder=True)
    if p.exists() and not p.is_dir():
        raise InputError("is a file, not a folder: choose another --out (pocketnav never turns a "
                         "file into a folder)", p)
    if p.is_dir() and any(p.iterdir()):
        if not written_by_pocketnav(p, legacy):
            raise InputError("folder exists and was not written by pocketnav: refusing to replace "
                             "it (choose a new or empty --out)", p)
        if not force:
            raise InputError("folder exists (an earlier pocketnav output): pass --force to replace "
                             "it", p)
    return p


def check_output_file(out: str | Path, inputs: Iterable[str | Path | None] = (),
                      force: bool = False) -> Path:
    """Apply the rule (module docstring) to an output file before anything is computed."""
    p = Path(out)
    r = p.resolve()
    _check_inputs(r, _resolved(inputs), folder=False)
    if p.is_dir():
        raise InputError("is a folder: --out names the file to write", p)
    if p.exists() and not force and not written_by_pocketnav(p):
        raise InputError("file exists and was not written by pocketnav: refusing to overwrite it "
                         "(choose another --out, or pass --force)", p)
    return p
