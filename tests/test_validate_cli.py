"""`pocketnav validate` on a temporary data folder holding a SUBSET of the shared datasets (symlinks
to a few units of each), plus report structure, atomic replacement and error isolation."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from conftest import SHARED_DATA, data_dir, require_data
from pocketnav import validate as v
from pocketnav.cli import main
from pocketnav.errors import InputError


def _link(src: Path, dst: Path) -> None:
    """Symlink a file, or a folder's files (real folders: pathlib's rglob does not enter
    symlinked folders before Python 3.13)."""
    if src.is_dir():
        for f in src.rglob("*"):
            if f.is_file():
                _link(f, dst / f.relative_to(src))
        return
    dst.parent.mkdir(parents=True, exist_ok=True)
    os.symlink(src, dst)


@pytest.fixture(scope="module")
def subset(tmp_path_factory) -> tuple[Path, dict[str, set[str]]]:
    """DATA/ (symlinked files) with one ipin2023 trial, one oxford walk, two sp_sw_har executions, one rtt_hku scene
    with two circles, two ble_tetam tracks, and an unknown extra folder (ignored)."""
    for name in ("ipin2023", "oxford_steps", "sp_sw_har", "rtt_hku", "ble_tetam"):
        data_dir(name)  # skips (fails when CI is set) on a missing dataset
    d = tmp_path_factory.mktemp("data")
    expect: dict[str, set[str]] = {}
    ip = SHARED_DATA / "ipin2023"
    if ip.is_dir():
        for f in ("BLE_Locations.csv", "references.csv"):
            _link(ip / f, d / "ipin2023" / f)
        trial = sorted((ip / "logfiles").glob("*.txt"))[-1]
        _link(trial, d / "ipin2023" / "logfiles" / trial.name)
        expect["ipin2023"] = {trial.stem}
    ox = SHARED_DATA / "oxford_steps"
    walks = sorted(p.parent for p in ox.rglob("accelerometer.csv"))
    if walks:
        rel = walks[0].relative_to(ox)
        _link(walks[0], d / "oxford_steps" / rel)
        expect["oxford_steps"] = {rel.as_posix()}
    har = SHARED_DATA / "sp_sw_har" / "DATA"
    if har.is_dir():
        _link(har / "executions_info.csv", d / "sp_sw_har" / "DATA" / "executions_info.csv")
        files = sorted(har.glob("s02/s02_*_sp.csv"))[:2]
        for f in files:
            _link(f, d / "sp_sw_har" / "DATA" / "s02" / f.name)
        expect["sp_sw_har"] = {f.name[: -len("_sp.csv")] for f in files}
    rtt = SHARED_DATA / "rtt_hku" / "raw_data" / "Library"
    if rtt.is_dir():
        _link(rtt / "AP_idx_Library.csv", d / "rtt_hku" / "raw_data" / "Library" / "AP_idx_Library.csv")
        for c in sorted(p for p in rtt.iterdir() if p.is_dir())[:2]:
            _link(c, d / "rtt_hku" / "raw_data" / "Library" / c.name)
    tet = SHARED_DATA / "ble_tetam"
    if tet.is_dir():
        _link(tet / "cnf", d / "ble_tetam" / "cnf")
        # the two smallest tracks (leave-one-track-out needs two)
        for trk in sorted((tet / "trk").glob("*.mbd"), key=lambda p: p.stat().st_size)[:2]:
            _link(trk, d / "ble_tetam" / "trk" / trk.name)
    (d / "not_a_known_dataset").mkdir()
    return d, expect


@pytest.fixture(scope="module")
def report(subset, tmp_path_factory):
    data, _ = subset
    out = tmp_path_factory.mktemp("out") / "report"
    code = main(["validate", "--data", str(data), "--out", str(out), "--jobs", "2"])
    return code, out


@pytest.mark.realdata
def test_report_structure_on_a_subset(subset, report):
    data, expect = subset
    code, out = report
    doc = json.loads((out / "validation.json").read_text())
    assert doc["format"] == "pocketnav-validation" and doc["version"]
    found = doc["inputs"]["datasets_found"]
    assert set(found) == {p.name for p in data.iterdir() if p.name in v.KNOWN_DATASETS}
    assert "not_a_known_dataset" not in doc["datasets"]
    assert doc["inputs"]["ignored_folders"] == ["not_a_known_dataset"]
    for name, e in doc["datasets"].items():
        assert e["status"] in ("ok", "no-check"), (name, e.get("error"))
        if e["status"] == "ok":
            assert e["units"], name
            assert isinstance(e["summary"], dict)
            for fig in e["figures"]:
                assert (out / fig).is_file()
        if name in expect and e["status"] == "ok":
            # exactly the units of the subset: discovery follows what is present
            assert set(e["units"]) == expect[name]
    assert code == 0
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for name in found:
        assert f"## {name}:" in md
    assert "data:image/png;base64," in html
    assert doc["timing"]["total_s"] > 0


@pytest.mark.realdata
def test_rerun_replaces_and_foreign_folder_is_refused(subset, report, tmp_path):
    data, _ = subset
    _, out = report
    first = json.loads((out / "validation.json").read_text())["created_utc"]
    # an earlier report is replaced only with --force (the output rule)
    assert main(["validate", "--data", str(data), "--out", str(out), "--dataset", "ipin2023",
                 "--jobs", "1"]) == 2
    assert main(["validate", "--data", str(data), "--out", str(out), "--dataset", "ipin2023",
                 "--jobs", "1", "--force"]) == 0
    doc = json.loads((out / "validation.json").read_text())
    assert list(doc["datasets"]) == ["ipin2023"] and doc["created_utc"] >= first
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    assert main(["validate", "--data", str(data), "--out", str(foreign)]) == 2
    assert main(["validate", "--data", str(data), "--out", str(foreign), "--force"]) == 2
    assert (foreign / "notes.txt").read_text() == "keep me"
    assert main(["validate", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "o")]) == 2


@pytest.mark.realdata
def test_a_failing_check_is_isolated(subset, tmp_path, monkeypatch):
    data, _ = subset
    require_data(data / "ipin2023", "the subset's ipin2023 trial")
    from pocketnav.datasets import ipin2023

    def boom(root):
        raise InputError("deliberately broken check", root)

    monkeypatch.setattr(ipin2023, "validate", boom)
    doc = v.run_validation(data, tmp_path / "o", jobs=1, datasets=("ipin2023", "sp_sw_har"))
    assert doc["datasets"]["ipin2023"]["status"] == "error"
    assert "deliberately broken check" in doc["datasets"]["ipin2023"]["error"]
    assert doc["datasets"]["sp_sw_har"]["status"] in ("ok", "no-check")
    assert (tmp_path / "o" / "report.md").is_file()


def test_to_json_and_no_known_dataset(tmp_path):
    assert v.to_json({"a": np.float64("nan"), "b": (np.int64(3), np.inf), 1: Path("x")}) == \
        {"a": None, "b": [3, None], "1": "x"}
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no known dataset"):
        v.run_validation(tmp_path / "empty", tmp_path / "o")


@pytest.mark.realdata
def test_a_module_that_fails_to_import_is_an_error_not_a_crash(subset, tmp_path, monkeypatch):
    data, _ = subset
    require_data(data / "ipin2023", "the subset's ipin2023 trial")
    real = v.importlib.import_module

    def fake(name, *a, **k):
        if name == "pocketnav.datasets.ipin2023":
            raise ImportError("a dependency of the check is missing")
        return real(name, *a, **k)

    monkeypatch.setattr(v.importlib, "import_module", fake)
    entry = v.run_dataset("ipin2023", data / "ipin2023", None)
    assert entry["status"] == "error" and "dependency" in entry["error"]
    assert v.run_dataset("no_such_dataset", data, None)["status"] == "no-check"
