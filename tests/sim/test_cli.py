"""`pocketnav simulate`: exit codes, refusal to overwrite, errors naming the key; another scenario."""

from __future__ import annotations

from pathlib import Path

from pocketnav.cli import main
from pocketnav.session import read_session
from pocketnav.sim import REPLICA

SMALL = REPLICA.parent / "small-office.toml"


def test_simulate_small_scenario(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", str(SMALL), "--out", str(out), "--seed", "3"]) == 0
    s = read_session(out / "walk")
    assert s.meta["simulated"]["scenario"] == "small-office" and s.meta["simulated"]["seed"] == 3
    assert s.meta["simulated"]["placement"] == "back_inv"
    assert len(s.anchors) == 4 and len(s.wifi["phone"]) > 0
    assert main(["simulate", str(SMALL), "--out", str(out)]) == 2
    assert "pass --force to replace it" in capsys.readouterr().err
    assert main(["simulate", str(SMALL), "--out", str(out), "--force"]) == 0
    assert read_session(out / "walk").meta["simulated"]["seed"] == 1  # the scenario's own seed


def test_simulate_bad_scenario(tmp_path: Path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL.read_text(encoding="utf-8").replace("speed_mps = 1.2", "speed_mps = -1.2"),
                   encoding="utf-8")
    assert main(["simulate", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "walker.speed_mps" in err and "bad.toml" in err
    assert not (tmp_path / "o").exists()
