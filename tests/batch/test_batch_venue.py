"""pocketnav batch in the venue mode (``model.venue``) on real IPIN 2023 logfiles: each logfile
tracked with the venue methods and scored as ``pocketnav ipin-eval`` scores it, and a malformed
logfile one error row with its file and line."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest

from conftest import data_dir
from pocketnav.batch import run_batch
from pocketnav.cli import main

pytestmark = pytest.mark.realdata  # reads ../shared/data/ipin2023

SURVEY = ["IPIN2023_T3_TrainingTrial23_repetition01.txt",
          "IPIN2023_T3_TrainingTrial23_repetition02.txt"]
WALK = "IPIN2023_T3_TrainingTrial23_repetition03.txt"  # a repetition the venue was not built from
METHODS = ("pdr", "fused")
BAD_LINE = 89  # the logfile's first WIFI line


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two survey logfiles and the side files as a user lays them out, the venue built from them,
    and a folder of walks: another repetition, and a copy cut short with a malformed WIFI line."""
    root = data_dir("ipin2023")
    d = tmp_path_factory.mktemp("site")
    for sub in ("survey", "walks"):
        (d / sub).mkdir()
    for name in SURVEY:
        shutil.copy(root / "logfiles" / name, d / "survey" / name)
    shutil.copy(root / "logfiles" / WALK, d / "walks" / WALK)
    lines = (root / "logfiles" / WALK).read_text(encoding="utf-8").splitlines()[:3000]
    assert lines[BAD_LINE - 1].startswith("WIFI;")
    lines[BAD_LINE - 1] = "WIFI;0.218;18876.3613;SSID2023_0006"
    (d / "walks" / "broken.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
    for name in ("references.csv", "BLE_Locations.csv"):
        shutil.copy(root / name, d / name)
    assert main(["venue", "build", str(d / "survey"), "--out", str(d / "venue.json")]) == 0
    (d / "spec.toml").write_text(f"""
[batch]
name = "venue"
methods = {json.dumps(list(METHODS))}
[model]
venue = "venue.json"
[[inputs]]
paths = ["walks"]
""", encoding="utf-8")
    return d


def test_a_venue_batch_scores_each_logfile_as_ipin_eval(site: Path, tmp_path: Path):
    from pocketnav.ipin_eval import evaluate_folder

    out = tmp_path / "out"
    doc = run_batch(site / "spec.toml", out, workers=2, processes=False, progress=False)
    stem = Path(WALK).stem
    assert doc["counts"] == {"recordings": 2, "run": 2, "reused": 0, "failed": 1,
                             "attempts": 2, "retried": 0}
    assert doc["inputs"]["model_sha256"] is not None
    with open(out / "table.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    # the malformed logfile: one error row, with its file and the line
    err = [r for r in rows if r["status"] == "error"]
    assert len(err) == 1 and err[0]["recording"] == "broken"
    assert err[0]["file"].endswith("walks/broken.txt") and err[0]["line"] == str(BAD_LINE)
    # the walk: every method, the numbers of ipin-eval on the same logfile
    ok = {r["method"]: r for r in rows if r["status"] == "ok"}
    assert set(ok) == set(METHODS) and all(r["recording"] == stem for r in ok.values())
    ref, _ = evaluate_folder(site / "venue.json", site / "walks", methods=METHODS)
    assert ref["trials"]["broken"].get("error")
    for m in METHODS:
        want = ref["trials"][stem]["methods"][m]
        for k in ("p75_m", "cep50_m", "cep95_m", "floor_hit"):
            assert float(ok[m][k]) == want[k], (m, k)
        assert int(ok[m]["n"]) == want["n_points"] > 0
        track = out / stem / f"track_{m}.csv"
        assert track.is_file() and "t_s,x_m,y_m,floor" in track.read_text()
    # the summary over the recordings is the venue's: p75 and CEP95 per method
    summary = (out / "summary.csv").read_text().splitlines()
    assert summary[0].startswith("walk,method,n,p75_m_mean") and "cep95_m_mean" in summary[0]
    assert len(summary) == 1 + len(METHODS)
