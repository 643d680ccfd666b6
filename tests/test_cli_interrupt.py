"""A Ctrl-C that an imported library re-raises as another exception is still an interrupt."""

from __future__ import annotations

import pocketnav.cli as cli


def test_an_interrupt_reraised_inside_an_import_exits_130(monkeypatch, capsys):
    def app(**_kw):
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt:  # what numba's import does with it
            raise ImportError("numba._devicearray failed to import") from None

    monkeypatch.setattr(cli, "app", app)
    assert cli.main(["info", "x"]) == 130
    assert "aborted" in capsys.readouterr().err


def test_an_unexpected_error_is_still_an_internal_error(monkeypatch, capsys):
    def app(**_kw):
        raise ImportError("a real missing module")

    monkeypatch.setattr(cli, "app", app)
    assert cli.main(["info", "x"]) == 1
    assert "internal error: ImportError" in capsys.readouterr().err
