"""Strict CSV reading and atomic writing, with errors that name the file and the line.

The session format's CSV files have one header line of column names (with units) followed by data
rows. Readers map columns by name (order is free, unknown columns are ignored), so files written by
other tools stay readable as long as they carry the required names.
"""

from __future__ import annotations

import csv
import glob
import hashlib
import io
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from pocketnav.errors import InputError
from pocketnav.outputs import MARKER

LINE = "__line__"
"""Key of the per-row line numbers in :func:`read_table`'s result."""


def read_bytes(path: Path, what: str = "CSV text") -> bytes:
    """A text file's bytes, or an InputError naming the file (missing, a folder, unreadable, binary)."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError("file not found", path) from None
    except IsADirectoryError:
        raise InputError(f"expected {what}, found a directory", path) from None
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", path) from None
    if b"\x00" in raw:
        raise InputError(f"binary data (NUL bytes) where {what} was expected", path)
    return raw


def read_text(path: Path, what: str = "CSV text") -> str:
    """A text file's UTF-8 text (a leading byte-order mark dropped), or an InputError naming the
    file (:func:`read_bytes`) and, for bytes that are not UTF-8, the line."""
    raw = read_bytes(path, what)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise InputError("expected UTF-8 text", path, line) from None


def read_json(path: Path, what: str = "JSON text") -> Any:
    """A JSON file's document (:func:`read_text`), or an InputError naming the file and the line
    of a syntax error."""
    text = read_text(path, what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON ({exc.msg})", path, exc.lineno) from None


def read_table(
    path: str | Path,
    required: Sequence[str],
    optional: Sequence[str] = (),
    text_columns: Sequence[str] = (),
    allow_empty: bool = False,
    counts: dict[str, int] | None = None,
) -> dict[str, np.ndarray]:
    """Read a headed CSV into ``{column: array}``.

    Parameters
    ----------
    path : path
        The CSV file.
    required : sequence of str
        Column names that must be present.
    optional : sequence of str
        Column names read when present.
    text_columns : sequence of str
        Columns kept as strings; all others must parse as floats (``nan`` is accepted and left for
        the caller's repair rules).
    allow_empty : bool
        Whether a file with a header and no rows is acceptable.
    counts : dict, optional
        When given, a last data line without its line end (a file cut while it was written: the
        line may end inside a number, which would read as a changed value) is dropped and counted
        as ``counts["unterminated_last_line_dropped"] = 1``; without it such a line is read.

    Returns
    -------
    dict
        One array per column found, plus ``LINE`` (``"__line__"``): the 1-based line number of
        each row, for error messages after filtering.

    Raises
    ------
    InputError
        Missing file or header, missing column, wrong number of fields or a non-numeric value, with
        the file and 1-based line number.
    """
    path = Path(path)
    text = read_text(path)
    lines = text.splitlines()
    if counts is not None and len(lines) >= 2 and not text.endswith(("\n", "\r")):
        lines = lines[:-1]
        counts["unterminated_last_line_dropped"] = 1
    if not lines or not lines[0].strip():
        raise InputError(f"empty file: expected a header line with columns {list(required)}", path, 1)
    try:
        header = next(csv.reader([lines[0]]))
    except csv.Error as exc:
        raise InputError(f"unreadable header ({exc})", path, 1) from None
    header = [h.strip() for h in header]
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError(f"missing column(s) {missing}; expected a header with {list(required)}, "
                         f"found {header}", path, 1)
    wanted = [c for c in list(required) + list(optional) if c in header]
    col_idx = {c: header.index(c) for c in wanted}
    ncol = len(header)
    fast = _fast_numeric(lines, ncol, [col_idx[c] for c in wanted if c not in text_columns],
                         bool(text_columns and any(c in header for c in text_columns)))
    if fast is not None:
        fast_out = {c: fast[:, j] for j, c in enumerate(c for c in wanted if c not in text_columns)}
        if not len(fast) and not allow_empty:
            raise InputError("no data rows after the header", path, 2)
        fast_out[LINE] = np.arange(2, len(fast) + 2, dtype=np.int64)
        return fast_out
    rows: list[list[str]] = []
    linenos: list[int] = []
    for lineno, fields in _iter_rows(lines, path):
        if len(fields) != ncol:
            raise InputError(f"expected {ncol} comma-separated fields ({','.join(header)}), "
                             f"found {len(fields)}", path, lineno)
        rows.append(fields)
        linenos.append(lineno)
    if not rows and not allow_empty:
        raise InputError("no data rows after the header", path, 2)
    out: dict[str, np.ndarray] = {}
    for c in wanted:
        k = col_idx[c]
        col = [r[k].strip() for r in rows]
        if c in text_columns:
            for j, v in enumerate(col):
                if v == "":
                    raise InputError(f"empty value in column {c!r}", path, _lineno_of(lines, j))
            out[c] = np.array(col, dtype=str)
        else:
            out[c] = _parse_floats(col, c, path, lines)
    out[LINE] = np.array(linenos, dtype=np.int64)
    return out


def _fast_numeric(lines: list[str], ncol: int, cols: list[int], has_text: bool) -> np.ndarray | None:
    """numpy's C parser for the common case (all-numeric, no blank lines, no quotes); None to fall
    back to the line-by-line reader, which finds and names the offending line."""
    if has_text or len(lines) < 2:
        return None
    body = lines[1:]
    if any(not ln.strip() or '"' in ln for ln in body):
        return None
    try:
        a = np.loadtxt(body, delimiter=",", dtype=np.float64, ndmin=2, comments=None)
    except ValueError:
        return None
    if a.shape[1] != ncol:
        return None
    return a[:, cols]


def _iter_rows(lines: list[str], path: Path) -> Iterator[tuple[int, list[str]]]:
    for i, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        if '"' in line:
            try:
                fields = next(csv.reader([line]))
            except csv.Error as exc:
                raise InputError(f"malformed CSV quoting ({exc})", path, i) from None
        else:
            fields = line.split(",")
        yield i, fields


def _lineno_of(lines: list[str], row: int) -> int:
    """1-based line number of the ``row``-th non-blank data row."""
    seen = -1
    for i, line in enumerate(lines[1:], start=2):
        if line.strip():
            seen += 1
            if seen == row:
                return i
    return len(lines)


def _parse_floats(col: list[str], name: str, path: Path, lines: list[str]) -> np.ndarray:
    try:
        return np.array(col, dtype=np.float64) if col else np.zeros(0)
    except ValueError:
        pass
    for j, v in enumerate(col):
        try:
            float(v)
        except ValueError:
            raise InputError(f"column {name!r}: expected a number, found {v[:40]!r}", path,
                             _lineno_of(lines, j)) from None
    raise InputError(f"column {name!r}: unparseable numbers", path)  # pragma: no cover


def format_table(columns: dict[str, np.ndarray]) -> str:
    """CSV text for ``{name: 1-D array}``; floats use the shortest repr that round-trips exactly."""
    names = list(columns)
    n = len(next(iter(columns.values()))) if columns else 0
    cols = []
    for c in names:
        a = np.asarray(columns[c])
        if a.dtype.kind in "fc":
            cols.append([repr(float(v)) for v in a.tolist()])
        elif a.dtype.kind in "iub":
            cols.append([str(int(v)) for v in a.tolist()])
        else:
            vals = [str(v) for v in a.tolist()]
            for v in vals:
                if "," in v or '"' in v or "\n" in v:
                    raise InputError(f"column {c!r}: value {v!r} contains a comma, quote or newline")
            cols.append(vals)
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    for i in range(n):
        buf.write(",".join(col[i] for col in cols))
        buf.write("\n")
    return buf.getvalue()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def remove_stale_temps(dest: str | Path) -> int:
    """Remove the temporary siblings (``.NAME.tmp-PID-*``, ``.NAME.old-PID``) that a killed run
    writing ``dest`` left behind (their process no longer exists). Returns how many were removed."""
    dest = Path(dest)
    n = 0
    if not dest.parent.is_dir():
        return 0
    for q in dest.parent.glob(f".{glob.escape(dest.name)}.*"):
        parts = q.name[len(dest.name) + 2:].split("-")
        if len(parts) >= 2 and parts[0] in ("tmp", "old") and parts[1].isdigit() \
                and not _alive(int(parts[1])):
            if q.is_dir():
                shutil.rmtree(q, ignore_errors=True)
            else:
                q.unlink(missing_ok=True)
            n += 1
    return n


def _os_error(exc: OSError, dest: Path) -> InputError:
    return InputError(f"cannot write the output: {exc.strerror or exc}", dest)


@contextmanager
def atomic_dir(dest: str | Path, overwrite: bool = False) -> Iterator[Path]:
    """Build a directory in a temporary sibling and move it into place only on success.

    A failure inside the block (an exception, Ctrl-C) leaves no half-written output: the temporary
    folder is removed and ``dest`` is untouched; temporaries of an earlier killed run of the same
    output are removed first (:func:`remove_stale_temps`). The folder gets the marker file of
    :mod:`pocketnav.outputs` (so a later run knows pocketnav wrote it). Whether ``dest`` may be
    replaced is the caller's rule (:func:`pocketnav.outputs.check_output_dir`); ``overwrite`` only
    allows it here.
    """
    from pocketnav import __version__

    dest = Path(dest)
    if dest.exists() and not overwrite:
        raise InputError("output folder already exists (pass overwrite=True / --force)", dest)
    if dest.exists() and not dest.is_dir():
        raise InputError("is a file, not a folder", dest)
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(dest)
        tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.tmp-{os.getpid()}-", dir=dest.parent))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)  # mkdtemp's 0700 would survive the rename
        (tmp / MARKER).write_text(f"pocketnav {__version__}\n", encoding="utf-8")
    except OSError as exc:
        raise _os_error(exc, dest) from None
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    try:
        if dest.exists():
            old = dest.with_name(f".{dest.name}.old-{os.getpid()}")
            dest.rename(old)
            tmp.rename(dest)
            shutil.rmtree(old, ignore_errors=True)
        else:
            tmp.rename(dest)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise _os_error(exc, dest) from None


def atomic_write_text(dest: str | Path, text: str) -> None:
    """Write a file via a temporary sibling and an atomic rename (an OSError becomes an
    :class:`InputError` naming ``dest``, not the temporary file)."""
    dest = Path(dest)
    if dest.is_dir():
        raise InputError("is a folder, not a file", dest)
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.tmp-{os.getpid()}-", dir=dest.parent)
    except OSError as exc:
        raise _os_error(exc, dest) from None
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would make results unreadable to others
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        os.replace(tmp, dest)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        if isinstance(exc, OSError):
            raise _os_error(exc, dest) from None
        raise


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file read in 1 MiB blocks, or of a folder: every file under it in
    sorted order, each as its relative POSIX path, a NUL byte and its bytes."""
    path = Path(path)
    h = hashlib.sha256()
    files = [(q, q.relative_to(path).as_posix().encode() + b"\0")
             for q in sorted(path.rglob("*")) if q.is_file()] if path.is_dir() else [(path, b"")]
    for q, head in files:
        h.update(head)
        with open(q, "rb") as fh:
            while block := fh.read(1 << 20):
                h.update(block)
    return h.hexdigest()
