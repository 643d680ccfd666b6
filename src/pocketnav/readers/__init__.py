"""Reader registry: load a :class:`~pocketnav.session.Session` from any registered format.

A reader is a small object with

``name``
    a short id (``"session-folder"``, ``"getsensordata"``, ...),
``sniff(path) -> bool``
    a cheap test (a few bytes, a few lines or the folder layout; never a full parse) that says
    whether the path is in this reader's format,
``load(path) -> Session``
    the full read, raising :class:`~pocketnav.errors.InputError` naming the file and line for bad
    input,
``load_without_truth(path) -> Session`` (optional)
    the same read leaving out the exact truth, for a format that keeps it in files of its own
    (the session folder's ``truth/``) and so can skip reading them.

:func:`load_session` asks every registered reader, in registration order, whether it recognises the
path and loads it with the first that does; when none does it raises an InputError listing the
known formats. It then checks that the session's logs share one clock
(:func:`~pocketnav.session.check_time_bases`), once, whatever the format. ``load_session(path,
truth=False)`` gives the session without its exact truth (``truth`` and ``truth_steps`` None),
read with the reader's ``load_without_truth`` when it has one: what ``pocketnav track`` reads,
which never uses the truth. Built-in readers (one module per format in this package): the project's session
folders, GetSensorData logfiles, and thin adapters over the raw-file loaders of the public datasets.
Those loaders (discovery of a dataset's units, the ``*Info`` records, the file parsers) live here
too, one private module per dataset (``_<dataset>_files``), so that reading a file never needs the
dataset checks of :mod:`pocketnav.datasets`, which sit above the readers and re-export the loaders
under their own names. Add a reader with :func:`register` (see ``docs/readers.md``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pocketnav.errors import ConfigError, InputError
from pocketnav.session import Session, check_time_bases

__all__ = ["Reader", "register", "unregister", "readers", "find_reader", "load_session",
           "PENDING"]


@dataclass(frozen=True)
class Reader:
    """One registered format.

    Parameters
    ----------
    name : str
        Unique short id.
    sniff : callable(Path) -> bool
        Cheap recognition test; must not raise for paths of other formats.
    load : callable(Path) -> Session
        Full reader.
    description : str
        One line: what the input looks like (shown when nothing matches).
    load_without_truth : callable(Path) -> Session, optional
        The full read without the exact truth (``truth``, ``truth_steps`` left None), for a
        format whose truth is in files of its own that it can then leave unread; without it
        ``load_session(path, truth=False)`` calls ``load`` and drops the truth.
    """

    name: str
    sniff: Callable[[Path], bool]
    load: Callable[[Path], Session]
    description: str = ""
    load_without_truth: Callable[[Path], Session] | None = None


_REGISTRY: list[Reader] = []
_BUILTINS_LOADED = False

# Modules in pocketnav.readers, registered in this order when importable.
_BUILTIN_MODULES = ("session_folder", "getsensordata", "oxford_steps", "sp_sw_har", "rtt_hku",
                    "ble_tetam")

PENDING: list[str] = []
"""Kept for compatibility and always empty: every built-in reader module ships with the package, so
one that is missing or fails to import raises ImportError instead of being left out silently."""


def register(reader: Reader, replace: bool = False) -> Reader:
    """Add a reader to the registry (after the built-ins, so built-ins are asked first).

    Parameters
    ----------
    reader : Reader
        Any object with ``name``, ``sniff`` and ``load``.
    replace : bool
        Replace a registered reader of the same name instead of refusing.

    Raises
    ------
    ConfigError
        If the object lacks the interface or the name is taken (and ``replace`` is False).
    """
    for attr in ("name", "sniff", "load"):
        if not hasattr(reader, attr):
            raise ConfigError(f"a reader needs 'name', 'sniff' and 'load'; {reader!r} has no {attr!r}")
    if not callable(reader.sniff) or not callable(reader.load):
        raise ConfigError(f"reader {reader.name!r}: sniff and load must be callables")
    for i, r in enumerate(_REGISTRY):
        if r.name == reader.name:
            if not replace:
                raise ConfigError(f"a reader named {reader.name!r} is already registered")
            _REGISTRY[i] = reader
            return reader
    _REGISTRY.append(reader)
    return reader


def unregister(name: str) -> None:
    """Remove a reader by name (no error when absent)."""
    _REGISTRY[:] = [r for r in _REGISTRY if r.name != name]


def _load_builtins() -> None:
    global _BUILTINS_LOADED
    if _BUILTINS_LOADED:
        return
    builtin: list[Reader] = []
    for mod_name in _BUILTIN_MODULES:
        try:
            mod = importlib.import_module(f"pocketnav.readers.{mod_name}")
        except ImportError as exc:  # a broken install: fail loudly, never skip the format
            raise ImportError(f"built-in reader pocketnav.readers.{mod_name} failed to import: "
                              f"{exc}") from exc
        builtin.append(mod.READER)
    user = list(_REGISTRY)
    _REGISTRY[:] = builtin + [r for r in user if r.name not in {b.name for b in builtin}]
    _BUILTINS_LOADED = True


def readers() -> tuple[Reader, ...]:
    """The registered readers, in the order :func:`load_session` asks them."""
    _load_builtins()
    return tuple(_REGISTRY)


def find_reader(path: str | Path) -> Reader:
    """The first registered reader whose ``sniff`` recognises ``path``.

    Raises
    ------
    InputError
        If the path does not exist or no reader recognises it (the message lists the formats).
    """
    p = Path(path)
    if not p.exists():
        raise InputError("not found", p)
    for r in readers():
        try:
            ok = bool(r.sniff(p))
        except OSError:
            ok = False
        if ok:
            return r
    known = "; ".join(f"{r.name} ({r.description})" if r.description else r.name
                      for r in readers())
    raise InputError(f"unrecognised input format; known formats: {known}", p)


def load_session(path: str | Path, truth: bool = True) -> Session:
    """Load a session from any registered format (see the module docstring); with ``truth=False``
    without its exact truth (``Session.truth`` and ``truth_steps`` None, the truth files of a
    session folder not opened)."""
    p = Path(path)
    r = find_reader(p)
    s = r.load(p) if truth or r.load_without_truth is None else r.load_without_truth(p)
    if not isinstance(s, Session):  # a reader bug, not bad input
        raise TypeError(f"reader returned {type(s).__name__}, expected Session")
    if not truth:  # the same session whichever reader read it
        s.truth = s.truth_steps = None
    check_time_bases(s)
    return s
