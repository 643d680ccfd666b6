"""`pocketnav calibrate` stores the EKF Q/R it tuned; `track` and `evaluate` use it by default."""

from __future__ import annotations

import json
from pathlib import Path

from pocketnav.cli import main
from pocketnav.fusion.config import EkfConfig, FusionConfig
from pocketnav.model import load_model


def _header_config(track_csv: Path) -> dict:
    for line in track_csv.read_text().splitlines():
        if line.startswith("# config:"):
            return json.loads(line[len("# config:"):])
    raise AssertionError("no config line in the track header")


def test_calibrate_stores_tuned_ekf_and_track_uses_it(replica_dir: Path, tmp_path: Path) -> None:
    model = tmp_path / "model.json"
    assert main(["calibrate", str(replica_dir / "calibration"), "--out", str(model)]) == 0
    doc = json.loads(model.read_text())
    tuned = doc["fusion"]["ekf"]
    assert set(doc["fusion"]) == {"ekf", "ekf_hb", "ekf_tc"} and "ekf" not in doc["config"]
    assert set(tuned) == set(EkfConfig().to_dict()) and tuned != EkfConfig().to_dict()
    assert doc["fit_stats"]["fusion_tuning"]["ekf"]["scored_against"] == "truth"
    assert load_model(model).fusion.ekf.to_dict() == tuned
    out = tmp_path / "t.csv"
    assert main(["track", str(replica_dir / "path3"), "--model", str(model), "--method",
                 "ekf-smart", "--out", str(out)]) == 0
    assert _header_config(out) == tuned
    # an explicit --ekf-config wins over the model's
    own = tmp_path / "ekf.json"
    own.write_text(json.dumps(EkfConfig().to_dict()))
    assert main(["track", str(replica_dir / "path3"), "--model", str(model), "--method",
                 "ekf-smart", "--out", str(out), "--ekf-config", str(own)]) == 0
    assert _header_config(out) == EkfConfig().to_dict()


def test_untuned_model_falls_back_to_defaults(replica_dir: Path, tmp_path: Path) -> None:
    model = tmp_path / "model.json"
    assert main(["calibrate", str(replica_dir / "calibration"), "--out", str(model),
                 "--no-tune-ekf", "--no-step-model"]) == 0
    doc = json.loads(model.read_text())
    assert "ekf" not in doc["config"] and doc["fusion"] is None
    m = load_model(model)
    assert not m.fusion_tuned and m.fusion == FusionConfig()
