"""The README's library snippet gives the CLI's exact track (issue 16, item 4): the library and
`pocketnav calibrate` + `pocketnav track` run the same pipeline, tuning included."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from pocketnav.cli import main

README = Path(__file__).resolve().parents[1] / "README.md"


def _snippet() -> str:
    text = README.read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "the README has no python snippet"
    return blocks[0]


def test_readme_snippet_equals_pocketnav_track(replica_dir: Path, tmp_path: Path) -> None:
    code = _snippet().replace('"sim/calibration"', repr(str(replica_dir / "calibration")))
    code = code.replace('"sim/path1"', repr(str(replica_dir / "path1")))
    assert str(replica_dir) in code, "the snippet no longer reads sim/calibration and sim/path1"
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)  # noqa: S102 - the project's own README
    track = ns["track"]
    found = re.search(r'model, "([a-z-]+)"\)', _snippet())
    assert found, "the snippet's run_method call changed shape"
    method = found.group(1)
    model = tmp_path / "model.json"
    out = tmp_path / "t.csv"
    assert main(["calibrate", str(replica_dir / "calibration"), "--out", str(model)]) == 0
    assert main(["track", str(replica_dir / "path1"), "--model", str(model), "--method", method,
                 "--out", str(out)]) == 0
    rows = [ln for ln in out.read_text().splitlines() if not ln.startswith("#")]
    head = rows[0].split(",")
    data = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    np.testing.assert_allclose(data[:, head.index("t_s")], track.t_s, rtol=0, atol=1e-9)
    np.testing.assert_allclose(data[:, head.index("x_m")], track.x_m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(data[:, head.index("y_m")], track.y_m, rtol=0, atol=1e-9)
