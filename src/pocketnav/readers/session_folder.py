"""Reader for the project's own session folder format (:mod:`pocketnav.session`)."""

from __future__ import annotations

import json
from pathlib import Path

from pocketnav.session import FORMAT_NAME, Session, read_session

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
    """Read the folder with :func:`pocketnav.session.read_session`."""
    return read_session(path)


def _registry_entry():  # noqa: ANN202
    from pocketnav.readers import Reader

    return Reader(NAME, sniff, load, "pocketnav session folder: a directory with meta.json")


READER = _registry_entry()
