"""The demo on the replica with the default seed: the paper's ordering and its p90 targets.

This is the issue's "Must show" (issue 6): EKF-smart has the lowest RMSE and the lowest p90 of the
five methods on every path; its p90 is <= 2.9 / 4.4 / 6.3 m on paths 1 / 2 / 3 (the paper's);
WLS-smart beats WLS-phone, EKF-smart beats EKF-phone and IMU on every path. The demo runs once per
test session (about half a minute).
"""

from __future__ import annotations

import json

import pytest

from pocketnav.fusion.methods import METHODS
from pocketnav.report import paper

PATHS = ("path1", "path2", "path3")


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    from pocketnav.demo import run_demo

    out = tmp_path_factory.mktemp("demo") / "out"
    res = run_demo(out, progress=False, echo=None)
    return out, res


def test_demo_writes_everything(demo_out):
    out, res = demo_out
    on_disk = json.loads((out / "results.json").read_text())
    assert set(on_disk["paths"]) == set(PATHS)
    assert on_disk["seed"] == res["seed"] and on_disk["version"]
    for p in PATHS:
        m = json.loads((out / p / "metrics.json").read_text())
        assert set(m["methods"]) == set(METHODS)
        for st in m["methods"].values():
            assert set(st) >= {"rmse_m", "p90_m", "p75_m", "mean_m", "median_m", "ce95_m", "max_m",
                               "n_epochs"}
        assert set(m["anchors"]) >= {"phone_ge3_share", "combined_ge3_share"}
        assert m == on_disk["paths"][p]
        for meth in METHODS:
            head = (out / p / f"track_{meth}.csv").read_text().splitlines()[0]
            assert head.startswith("# pocketnav:")
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and "Table 1" in html and "Table 2" in html
    assert (out / "report.md").is_file() and (out / "model.json").is_file()
    assert (out / "figures" / "cdf_path1.png").is_file()


@pytest.mark.parametrize("path", PATHS)
def test_ekf_smart_is_best_and_meets_the_papers_p90(demo_out, path):
    _, res = demo_out
    m = res["paths"][path]["methods"]
    rmse = {k: m[k]["rmse_m"] for k in METHODS}
    p90 = {k: m[k]["p90_m"] for k in METHODS}
    msg = f"{path}: RMSE {rmse}, p90 {p90}"
    assert min(rmse, key=rmse.get) == "ekf-smart", msg
    assert min(p90, key=p90.get) == "ekf-smart", msg
    assert p90["ekf-smart"] <= paper.EKF_SMART_P90_M[path], msg
    assert rmse["wls-smart"] < rmse["wls-phone"], msg
    assert rmse["ekf-smart"] < rmse["ekf-phone"], msg
    assert rmse["ekf-smart"] < rmse["imu"], msg
