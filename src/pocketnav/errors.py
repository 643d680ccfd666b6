"""The project's own exception types.

Every error raised at a public boundary is a :class:`PocketnavError`; the CLI turns it into a
one-line message on stderr and exit code 2. Input errors name the file, the line (1-based, counting
the header as line 1) and what was expected.
"""

from __future__ import annotations

from pathlib import Path


class PocketnavError(Exception):
    """Base class of every error pocketnav raises on purpose."""


class ConfigError(PocketnavError, ValueError):
    """A configuration value, scenario file or argument is invalid."""


class NotFittedError(PocketnavError, ValueError):
    """A model was used before ``fit``."""


class InputError(PocketnavError, ValueError):
    """Bad input data: names the file, the line and what was expected.

    Parameters
    ----------
    message : str
        What was found and what was expected.
    path : str or Path, optional
        The file the problem is in.
    line : int, optional
        1-based line number in that file (the header is line 1).
    """

    def __init__(self, message: str, path: str | Path | None = None, line: int | None = None):
        self.path = None if path is None else str(path)
        self.line = line
        self.detail = message
        where = ""
        if self.path is not None:
            where = self.path + (f":{line}" if line is not None else "")
            where += ": "
        super().__init__(where + message)
