"""Reader for the project's own session folder format (:mod:`pocketnav.session`)."""

from __future__ import annotations

import json
from pathlib import Path

from pocketnav.session import FORMAT_NAME, Session, read_folder

NAME = "session-folder"


def sniff(path: str | Path) -> bool:
    """True for a directory holding a ``meta.json`` whose ``format`` is the session format's."""
    p = Path(path) / "meta.json"
    if not p.is_file():
        return False
    try:
        with p.open("rb") as fh:
            head = fh.read(65536)
        meta = json.loads(head.decode("utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        # a meta.json that does not parse is still meant as a session: let load() say what is wrong
        return True
    return isinstance(meta, dict) and meta.get("format") == FORMAT_NAME


def load(path: str | Path) -> Session:
    """Read the folder as :func:`pocketnav.session.read_session` does, but for its time-base check,
    which :func:`pocketnav.readers.load_session` runs (once) for every format."""
    return read_folder(path)


def load_without_truth(path: str | Path) -> Session:
    """:func:`load` leaving ``truth/`` unread (``truth`` and ``truth_steps`` None)."""
    return read_folder(path, truth=False)


def _registry_entry():  # noqa: ANN202
    from pocketnav.readers import Reader

    return Reader(NAME, sniff, load, "pocketnav session folder: a directory with meta.json",
                  load_without_truth)


READER = _registry_entry()
