"""The method table: names generated from the specs and parsed in one place, the CLI's choices and
help from the table, and a method added by one spec runs through track and evaluate."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from pocketnav.cli import app, main
from pocketnav.errors import InputError
from pocketnav.fusion.methods import (
    PAPER_METHODS,
    TABLE,
    MethodSpec,
    method_names,
    method_spec,
    register,
    unregister,
)

OLD_NAMES = ("imu", "wls-phone", "ekf-phone", "wls-smart", "ekf-smart", "ekf-phone-hb",
             "ekf-smart-hb", "ekf-phone-tc", "ekf-smart-tc", "ekf-smart-pl-tc", "ekf-smart-rts",
             "ekf-smart-hb-rts", "ekf-phone-tc-rts", "ekf-smart-tc-rts", "ekf-smart-pl-tc-rts")


MAP_NAMES = ("pf-smart-pl", "ekf-smart-pl-tc-rts-map", "pf-smart-pl-smooth")


def test_generated_names_are_the_methods_names_in_order() -> None:
    from pocketnav.fusion.methods import map_free_names

    assert tuple(TABLE) == OLD_NAMES + MAP_NAMES
    assert map_free_names() == OLD_NAMES  # the map-aware ones run only when asked
    assert all(spec.name == name for name, spec in TABLE.items())
    assert PAPER_METHODS == OLD_NAMES[:5]
    s = method_spec("ekf-smart-pl-tc-rts")
    assert (s.source, s.receivers, s.ranging, s.filter, s.smoother, s.config_key, s.wls) == \
        ("ranges", ("phone", "watch"), "pathloss", "tight", "rts", "ekf_tc", "wls-smart-pl")
    s = method_spec("ekf-smart-hb")
    assert (s.filter, s.config_key, s.wls, s.causal) == ("heading-bias", "ekf_hb", "wls-smart", True)
    assert method_names(filter="tight", smoother="none") == ("ekf-phone-tc", "ekf-smart-tc",
                                                             "ekf-smart-pl-tc")
    assert method_names(tuned=True, config_key="ekf") == ("ekf-phone", "ekf-smart")


@pytest.mark.parametrize("bad", ["ekf", "ekf-watch", "ekf-smart-rts-hb", "ekf-smart-x", "ekf-",
                                 "wls-magic", "ekf-phone-gmm", ""])
def test_unknown_names_are_refused_with_the_choices(bad: str) -> None:
    with pytest.raises(InputError, match="unknown method.*ekf-smart-pl-tc"):
        method_spec(bad)


@pytest.mark.parametrize("kw", [
    {"source": "ranges", "receivers": ("phone",), "ranging": "pathloss", "filter": "paper"},
    {"source": "fixes", "receivers": ("phone",), "ranging": "pathloss", "filter": "tight"},
    {"source": "fixes", "receivers": ("phone",), "ranging": "rtt"},
    {"source": "none", "receivers": ("phone",)},
    {"source": "fixes", "receivers": ("phone",), "ranging": "gmm", "smoother": "rts"},
    {"source": "ranges", "receivers": ("phone",), "ranging": "pathloss", "filter": "particle",
     "smoother": "rts"},
])
def test_inconsistent_specs_are_refused(kw: dict) -> None:
    with pytest.raises(InputError, match="inconsistent method spec"):
        MethodSpec(**kw)


def test_cli_help_lists_every_method_from_the_table(capsys: pytest.CaptureFixture[str]) -> None:
    from typer.testing import CliRunner

    out = CliRunner().invoke(app, ["track", "--help"], terminal_width=400).output
    assert "--method" in out
    flat = " ".join(out.split())
    for name in TABLE:
        assert name in flat, name
    assert main(["track", "x", "--method", "ekf-magic"]) == 2
    assert "unknown method 'ekf-magic'" in capsys.readouterr().err


def test_a_method_added_by_one_spec_runs_through_track_and_evaluate(replica_dir: Path,
                                                                   tmp_path: Path) -> None:
    """The paper's EKF on phone-only GMM fixes (``wls-phone-gmm``, an RSS ablation that had no
    filter): one spec, then ``track`` and ``evaluate`` take it with no other change."""
    spec = register(MethodSpec("fixes", ("phone",), "gmm", "paper", summary="test-only"))
    try:
        assert spec.name == "ekf-phone-gmm" and method_spec("ekf-phone-gmm") is spec
        with pytest.raises(InputError, match="already"):
            register(MethodSpec("fixes", ("phone",), "gmm", "paper"))
        model = tmp_path / "model.json"
        assert main(["calibrate", str(replica_dir / "calibration"), "--out", str(model),
                     "--no-tune-ekf"]) == 0
        out = tmp_path / "t.csv"
        assert main(["track", str(replica_dir / "path3"), "--model", str(model), "--method",
                     "ekf-phone-gmm", "--out", str(out)]) == 0
        lines = out.read_text().splitlines()
        assert lines[1] == '# method: "ekf-phone-gmm"'
        assert len([ln for ln in lines if not ln.startswith("#")]) > 100
        ev = tmp_path / "ev"
        assert main(["evaluate", str(replica_dir / "path3"), "--model", str(model), "--out",
                     str(ev), "--no-report"]) == 0
        metrics = json.loads((ev / "metrics.json").read_text())
        st = metrics["beyond_paper"]["methods"]["ekf-phone-gmm"]
        assert st["n"] > 100 and 0 < st["rmse_m"] < 50
        assert (ev / "track_ekf-phone-gmm.csv").is_file()
    finally:
        unregister("ekf-phone-gmm")
    assert "ekf-phone-gmm" not in TABLE
    with pytest.raises(InputError, match="built in"):
        unregister("ekf-smart")
