"""A small real venue for the live tests: built from one IPIN 2023 survey logfile (a few
seconds), and another logfile of the same building to stream into it."""

from __future__ import annotations

import shutil

import pytest

from conftest import data_dir

SURVEY = ["IPIN2023_T3_TrainingTrial23_repetition01.txt"]
OTHER = "IPIN2023_T3_TrainingTrial26_repetition01.txt"


@pytest.fixture(scope="session")
def ipin_venue(tmp_path_factory):
    """(Venue, its file)."""
    from pocketnav.venue.commands import venue_build

    root = data_dir("ipin2023")
    d = tmp_path_factory.mktemp("live_site")
    (d / "survey").mkdir()
    for name in SURVEY:
        shutil.copy(root / "logfiles" / name, d / "survey" / name)
    for name in ("references.csv", "BLE_Locations.csv"):
        shutil.copy(root / name, d / name)
    venue, _ = venue_build([d / "survey"], d / "venue.json")
    return venue, d / "venue.json"


@pytest.fixture(scope="session")
def other_log():
    return data_dir("ipin2023") / "logfiles" / OTHER


@pytest.fixture(scope="session")
def short_log(tmp_path_factory, other_log):
    """The first 90 s of ``other_log`` (its header; its first landmark is at 61 s): a quick
    stream."""
    lines = other_log.read_text(encoding="utf-8").splitlines()
    body = [ln for ln in lines if ln and not ln.startswith("%")]
    t0 = float(body[0].split(";")[1])
    keep = [ln for ln in lines if ln.startswith("%") or not ln.strip()
            or float(ln.split(";")[1]) < t0 + 90.0]
    p = tmp_path_factory.mktemp("short") / "short.txt"
    p.write_text("\n".join(keep) + "\n", encoding="utf-8")
    return p
