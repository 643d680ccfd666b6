"""steps.json from `pocketnav calibrate-steps` is used (issue 16, item 10: it was read by
nothing): `track --steps` replaces the model's step model (or gives the PDR one without a model)
and `calibrate --steps` stores it in the model and tunes with it instead of fitting one."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pocketnav.cli import main
from pocketnav.csvio import read_table
from pocketnav.imu import StepModel
from pocketnav.imu.step_model import step_model_document


def _steps_file(path: Path, a: float, b: float) -> Path:
    doc = step_model_document(StepModel(a, b), {"n_segments": 0}, ["test"])
    path.write_text(json.dumps(doc) + "\n", encoding="utf-8")
    return path


def _walked_m(csv: Path) -> float:
    body = csv.with_suffix(".body.csv")
    body.write_text("\n".join(ln for ln in csv.read_text().splitlines()
                              if not ln.startswith("#")) + "\n")
    t = read_table(body, ("t_s", "x_m", "y_m"))
    return float(np.nansum(np.hypot(np.diff(t["x_m"]), np.diff(t["y_m"]))))


def test_track_uses_the_step_file(replica_dir: Path, tmp_path: Path) -> None:
    s = str(replica_dir / "path3")
    d = StepModel.DEFAULT
    assert main(["track", s, "--method", "imu", "--out", str(tmp_path / "plain.csv")]) == 0
    steps = _steps_file(tmp_path / "steps.json", 2 * d.a_m_per_rad, 2 * d.b_m)  # twice as long
    assert main(["track", s, "--method", "imu", "--steps", str(steps),
                 "--out", str(tmp_path / "long.csv")]) == 0
    ratio = _walked_m(tmp_path / "long.csv") / _walked_m(tmp_path / "plain.csv")
    assert ratio == pytest.approx(2.0, rel=1e-6)
    head = [ln for ln in (tmp_path / "long.csv").read_text().splitlines() if ln.startswith("#")]
    assert any(str(steps) in ln for ln in head)  # the track names its step model's file


def test_a_bad_step_file_is_refused_naming_it(replica_dir: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "steps.json"
    bad.write_text('{"format": "pocketnav-step-model", "step_model": {"a_m_per_rad": "x"}}')
    assert main(["track", str(replica_dir / "path3"), "--method", "imu", "--steps", str(bad),
                 "--out", str(tmp_path / "t.csv")]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "internal error" not in err
    assert not (tmp_path / "t.csv").exists()


def test_calibrate_stores_and_tunes_with_the_step_file(replica_dir: Path, tmp_path: Path,
                                                       monkeypatch) -> None:
    import pocketnav.tuning as tuning

    steps = _steps_file(tmp_path / "steps.json", 0.61, 0.23)
    seen = []

    def tune_fusion(s, m, *a):  # noqa: ANN001, ANN002, ANN202 - stands in for tuning.tune_fusion
        seen.append(m.step_model)
        return m.fusion, {}

    monkeypatch.setattr(tuning, "tune_fusion", tune_fusion)
    # pipeline.calibrate_and_tune imports tune_fusion from pocketnav.tuning when it runs
    assert main(["calibrate", str(replica_dir / "path3"), "--steps", str(steps),
                 "--out", str(tmp_path / "m.json")]) == 0
    model = json.loads((tmp_path / "m.json").read_text())
    assert model["step_model"] == {"a_m_per_rad": 0.61, "b_m": 0.23}
    assert model["fit_stats"]["step_model_from"] == str(steps)
    assert seen == [StepModel(0.61, 0.23)]  # the tuning ran with the given step model
