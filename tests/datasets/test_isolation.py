"""Validation isolation (issue 16, item 11): one unit of a dataset that cannot be read gives an
error entry naming its file and reason; the rest of the dataset is still checked and summarised."""

from __future__ import annotations

import pytest

from conftest import data_dir
from pocketnav.errors import InputError


def _break_one(monkeypatch: pytest.MonkeyPatch, mod, key: str) -> str:
    """Make the dataset's loader refuse its first unit, as a file in an unexpected layout would."""
    first = mod.discover(data_dir(mod.NAME)).__getitem__(0)
    bad = getattr(first, key)
    real = mod.load

    def load(info):
        if getattr(info, key) == bad:
            raise InputError("expected columns M1 Ground Truth, found M1 Ground Truth_x", "walk.csv", 1)
        return real(info)

    monkeypatch.setattr(mod, "load", load)
    return bad


@pytest.mark.realdata
def test_oxford_steps_one_unreadable_walk(monkeypatch: pytest.MonkeyPatch) -> None:
    from pocketnav.datasets import oxford_steps as mod

    bad = _break_one(monkeypatch, mod, "walk_id")
    r = mod.validate(data_dir(mod.NAME))
    assert "walk.csv:1" in r["units"][bad]["error"] and r["summary"]["n_errors"] == 1
    others = [u for k, u in r["units"].items() if k != bad]
    assert others and all("count_error" in u for u in others)


@pytest.mark.realdata
def test_rtt_hku_one_unreadable_walk(monkeypatch: pytest.MonkeyPatch) -> None:
    from pocketnav.datasets import rtt_hku as mod

    walks = mod.discover(data_dir(mod.NAME))
    scene = walks[0].scene
    bad = _break_one(monkeypatch, mod, "walk_id")
    r = mod.validate(data_dir(mod.NAME), only=[scene])
    assert "M1 Ground Truth_x" in r["units"][bad]["error"] and r["summary"]["n_errors"] == 1
    assert any("wls" in u for k, u in r["units"].items() if k != bad)
