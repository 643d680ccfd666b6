"""Names a package exports but imports on first use (PEP 562), for the packages whose import
would otherwise cost every command or worker what only some need (:mod:`pocketnav.batch`,
:mod:`pocketnav.venue`)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, where: Mapping[str, str],
                 exported: list[str]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of ``package``: each name of ``where`` is read
    from its submodule ``package.<where[name]>`` when first asked for, then kept in the package's
    namespace; any other name is an AttributeError."""
    namespace = importlib.import_module(package).__dict__

    def __getattr__(name: str) -> Any:
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{where[name]}"), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exported))

    return __getattr__, __dir__


def pyplot(needed_by: str, without: str) -> Any:
    """``matplotlib.pyplot`` on the file-only Agg backend (unless a backend was chosen), imported
    on first use; a ConfigError naming ``needed_by`` and the ``without`` option when matplotlib
    is not installed (it is the ``plot`` extra)."""
    try:
        import matplotlib
    except ImportError:
        from pocketnav.errors import ConfigError

        raise ConfigError(f"{needed_by} need matplotlib: pip install 'pocketnav[plot]' "
                          f"(or pass {without})") from None
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt
