"""pocketnav batch: the spec schema, the merged table, resuming, isolation, dead workers."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from pocketnav.batch import Engine, load_spec, parse_spec, run_batch
from pocketnav.batch.spec import SCHEMA_GROUPS, schema_markdown
from pocketnav.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
METHODS = '["imu", "wls-smart", "ekf-smart"]'

TINY = """
[scenario]
name = "tiny"
seed = 1
[floor]
outline = [[0.0, 0.0], [30.0, 0.0], [30.0, 20.0], [0.0, 20.0]]
[[anchors]]
id = "a1"
x_m = 5.0
y_m = 10.0
[[anchors]]
id = "a2"
x_m = 25.0
y_m = 10.0
[[anchors]]
id = "a3"
x_m = 15.0
y_m = 3.0
[[anchors]]
id = "a4"
x_m = 15.0
y_m = 17.0
[devices.phone.wifi]
[devices.watch.wifi]
[[paths]]
name = "calibration"
role = "calibration"
waypoints = [[2.0, 10.0], [20.0, 10.0], [20.0, 16.0]]
[[paths]]
name = "walk"
waypoints = [[2.0, 4.0], [16.0, 4.0], [16.0, 12.0]]
"""


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny scenario simulated once, a model calibrated (untuned) on its calibration walk,
    and a copy of the walk with a malformed landmarks file."""
    from pocketnav.model import save_model
    from pocketnav.pipeline import calibrate_and_tune
    from pocketnav.session import read_session
    from pocketnav.sim import load_scenario, simulate

    d = tmp_path_factory.mktemp("batchdata")
    (d / "tiny.toml").write_text(TINY, encoding="utf-8")
    f = simulate(load_scenario(d / "tiny.toml"), d / "rec", seed=3)
    model, _ = calibrate_and_tune([read_session(f["calibration"])], tune=False)
    save_model(model, d / "model.json")
    shutil.copytree(f["walk"], d / "bad" / "broken")
    lm = d / "bad" / "broken" / "landmarks.csv"
    lines = lm.read_text().splitlines()
    lines[2] = "12.5,east,4.0"
    lm.write_text("\n".join(lines) + "\n")
    (d / "files.toml").write_text(f"""
[batch]
name = "files"
methods = {METHODS}
[model]
file = "model.json"
[[inputs]]
paths = ["rec/*"]
[[inputs]]
paths = ["bad"]
""", encoding="utf-8")
    return d


@pytest.fixture(scope="module")
def serial(data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("serial") / "out"
    run_batch(data / "files.toml", out, workers=1, processes=False, progress=False)
    return out


def test_schema_doc_is_current_and_lists_every_key():
    doc = (REPO / "docs" / "batch.md").read_text(encoding="utf-8")
    assert schema_markdown() in doc
    tables = {t: set(re.findall(r"^\| `([^`]+)` \|", body, re.M))
              for t, body in re.findall(r"### `([^`]+)`[^\n]*\n\n(\|.*?)(?:\n\n|\Z)", doc, re.S)}
    for title, _, keys in SCHEMA_GROUPS:
        assert tables[title] == set(keys), title


@pytest.mark.parametrize("text, match", [
    ('[batch]\nname = "x"\nworkers = 3\n[[inputs]]\npaths = ["rec"]',
     r"s\.toml: batch\.workers: unknown key"),
    ('[batch]\nname = "x"\nretries = "2"\n[[inputs]]\npaths = ["rec"]',
     r"batch\.retries: expected int, got str"),
    ('[batch]\n[[inputs]]\npaths = ["rec"]', r"batch\.name: required key missing"),
    ('[batch]\nname = "x"\n[[inputs]]\npaths = ["rec"]\nscenario = "small-office"',
     r"inputs\[0\]: give exactly one of paths, scenario"),
    ('[batch]\nname = "x"\n[[inputs]]\npaths = ["nothing-*"]', r"inputs\[0\]\.paths: 'nothing-\*' "
     "matches nothing"),
    ('[batch]\nname = "x"\nmethods = ["ekf-magic"]\n[[inputs]]\nscenario = "small-office"',
     r"batch\.methods: unknown method 'ekf-magic'"),
    ('[batch]\nname = "x"\n[[inputs]]\nscenario = "small-office"\nwalks = ["path9"]',
     r"inputs\[0\]\.walks: 'path9' is not a walk of small-office"),
])
def test_a_bad_spec_names_the_file_and_the_key(data: Path, tmp_path: Path, text: str, match: str):
    p = data / "s.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=match):
        load_spec(p)


def test_scenario_seeds_expand_to_one_recording_each(data: Path):
    s = parse_spec({"batch": {"name": "x"}, "inputs": [
        {"scenario": "small-office", "first_seed": 4, "n_seeds": 3}]}, "x.toml", data)
    assert [r.name for r in s.recordings] == [f"small-office-seed{i}" for i in (4, 5, 6)]
    assert s.recordings[0].walks == ("walk",)  # all but the calibration walk


def test_table_error_row_and_resume(data: Path, serial: Path, tmp_path: Path):
    table = (serial / "table.csv").read_text()
    rows = [r.split(",") for r in table.splitlines()[1:]]
    assert [(r[0], r[2], r[3]) for r in rows if r[3] == "ok"] == [
        (rec, m, "ok") for rec in ("calibration", "walk") for m in ("imu", "wls-smart", "ekf-smart")]
    err = [r for r in rows if r[3] == "error"]
    assert len(err) == 1 and err[0][0] == "broken"  # one error row, the file and its line
    assert err[0][-2].endswith("broken/landmarks.csv") and err[0][-1] == "3"
    doc = json.loads((serial / "batch.json").read_text())
    assert doc["counts"] == {"recordings": 3, "run": 3, "reused": 0, "failed": 1,
                             "attempts": 3, "retried": 0}
    # the same numbers as evaluating the recording directly
    from pocketnav.fusion.methods import run_methods
    from pocketnav.model import load_model
    from pocketnav.pipeline import evaluate_run
    from pocketnav.session import read_session

    s, model = read_session(data / "rec" / "walk"), load_model(data / "model.json")
    direct = evaluate_run(s, run_methods(s, model, ["imu", "wls-smart", "ekf-smart"], model.fusion))
    got = {r[2]: float(r[4]) for r in rows if r[0] == "walk"}
    assert got == {m: direct["methods"][m]["rmse_m"] for m in got}
    # resume: a deleted recording and a tampered file are run again, the rest is reused
    out = tmp_path / "out"
    shutil.copytree(serial, out)
    shutil.rmtree(out / "walk")
    trk = out / "calibration" / "track_imu.csv"
    trk.write_text(trk.read_text().replace("0.", "1.", 1))
    doc = run_batch(data / "files.toml", out, workers=1, processes=False, progress=False)
    assert doc["counts"]["run"] == 3 and doc["counts"]["reused"] == 0
    doc = run_batch(data / "files.toml", out, workers=1, processes=False, progress=False)
    assert (doc["counts"]["run"], doc["counts"]["reused"]) == (1, 2)  # only the failed one
    assert (out / "table.csv").read_text() == table
    assert (out / "summary.csv").read_text() == (serial / "summary.csv").read_text()


def test_an_output_folder_of_another_kind_is_refused(data: Path, tmp_path: Path):
    from pocketnav.errors import InputError

    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(InputError, match="not a pocketnav batch output"):
        run_batch(data / "files.toml", out, workers=1, processes=False, progress=False)
    assert (out / "notes.txt").read_text() == "keep me"


def test_two_worker_processes_one_killed_give_the_serial_table(data: Path, serial: Path,
                                                                tmp_path: Path):
    """The worker running ``walk`` dies (os._exit) on its first attempt: the task is retried on a
    live worker and the merged table is byte-identical to the one-worker run."""
    marker = tmp_path / "killed"

    def install(marker: str) -> None:
        import os
        from pathlib import Path

        import pocketnav.batch.tasks as t

        orig = t._model_file

        def dying(rec, ctx, tmp):
            if rec["name"] == "walk" and not Path(marker).exists():
                Path(marker).write_text("x")
                os._exit(1)
            return orig(rec, ctx, tmp)

        t._model_file = dying

    out = tmp_path / "out"
    with Engine("local", workers=2, retries=2) as eng:
        eng.client.run(install, str(marker))
        doc = run_batch(data / "files.toml", out, progress=False, engine=eng)
    assert marker.exists()
    assert doc["counts"]["retried"] == 1 and doc["counts"]["attempts"] == 4
    for f in ("table.csv", "summary.csv", "walk/rows.json", "walk/metrics.json"):
        assert (out / f).read_bytes() == (serial / f).read_bytes(), f


def test_simulated_seeds_match_the_demo_steps(data: Path, tmp_path: Path):
    """A scenario x seed runs as the demo does (simulate, calibrate on the calibration walk,
    evaluate the others): the same metrics as those steps run directly."""
    from pocketnav.fusion.methods import run_methods
    from pocketnav.pipeline import calibrate_and_tune, evaluate_run
    from pocketnav.session import read_session
    from pocketnav.sim import load_scenario, simulate

    spec = parse_spec({"batch": {"name": "sim", "methods": ["imu", "ekf-smart"]},
                       "model": {"tune": False},
                       "inputs": [{"scenario": "tiny.toml", "seeds": [3]}]}, "sim.toml", data)
    doc = run_batch(spec, tmp_path / "out", workers=2, processes=False, progress=False)
    assert doc["counts"]["failed"] == 0
    res = json.loads((tmp_path / "out" / "tiny-seed3" / "results.json").read_text())
    f = simulate(load_scenario(data / "tiny.toml"), tmp_path / "direct", seed=3)
    model, _ = calibrate_and_tune([read_session(f["calibration"])], tune=False)
    s = read_session(f["walk"])
    direct = evaluate_run(s, run_methods(s, model, ["imu", "ekf-smart"], model.fusion))
    assert res["paths"]["walk"]["methods"] == direct["methods"]
    assert not (tmp_path / "out" / ".batch" / "work" / "tiny-seed3").exists()


def test_the_progress_line_without_a_terminal_has_counts_and_time_left():
    import io

    from pocketnav.batch import Progress

    buf = io.StringIO()  # not a terminal: plain lines, at most one per every_s, and the last
    bar = Progress(4, stream=buf, every_s=3600.0)
    bar.update(reused=True)
    bar.update()
    bar.update(failed=True)
    bar.update()
    lines = buf.getvalue().splitlines()
    assert len(lines) == 2 and "\r" not in buf.getvalue()
    assert re.search(r"1/4 recordings \(1 reused, 0 failed\) elapsed 0m00s, left ", lines[0])
    assert re.search(r"4/4 recordings \(1 reused, 1 failed\) elapsed \d+m\d\ds, left 0m00s$",
                     lines[1])


def _square_or_fail(x: int) -> int:
    if x == 3:
        raise ValueError("three")
    return x * x


def test_map_tasks_keeps_the_order_and_isolates_a_failing_task():
    from pocketnav.batch import Failed, map_tasks

    got = map_tasks(_square_or_fail, {f"k{i}": (i,) for i in range(5)}, workers=2,
                    processes=False)
    assert list(got) == ["k0", "k1", "k2", "k3", "k4"]
    assert [got[k] for k in ("k0", "k1", "k2", "k4")] == [0, 1, 4, 16]
    assert isinstance(got["k3"], Failed) and got["k3"].reason == "ValueError: three"


def test_the_default_methods_are_the_demos_not_the_map_aware_ones():
    from pocketnav.batch import parse_spec
    from pocketnav.fusion.methods import TABLE, map_free_names

    spec = parse_spec({"batch": {"name": "d"},
                       "inputs": [{"scenario": "paper-replica", "seeds": [1]}]}, "t.toml")
    assert spec.methods == map_free_names() and set(TABLE) - set(spec.methods)
    assert all(not TABLE[m].needs_plan for m in spec.methods)


def test_a_seed_tuned_in_parts_gives_the_model_of_calibrate_and_tune(data: Path, tmp_path: Path):
    """With tuning, a seed runs as simulate + calibrate, one task per filter's grid search (on two
    workers), the tuned model, then its walks: the model and the metrics are those of
    ``calibrate_and_tune(tune=True)`` run in one piece."""
    from pocketnav.fusion.methods import run_methods
    from pocketnav.model import load_model
    from pocketnav.pipeline import calibrate_and_tune, evaluate_run
    from pocketnav.session import read_session
    from pocketnav.sim import load_scenario, simulate

    spec = parse_spec({"batch": {"name": "tuned", "methods": ["imu", "ekf-smart"]},
                       "inputs": [{"scenario": "tiny.toml", "seeds": [3]}]}, "sim.toml", data)
    doc = run_batch(spec, tmp_path / "out", workers=2, processes=False, progress=False)
    assert doc["counts"]["failed"] == 0
    f = simulate(load_scenario(data / "tiny.toml"), tmp_path / "direct", seed=3)
    model, tuned = calibrate_and_tune([read_session(f["calibration"])], tune=True)
    assert tuned is not None and model.fusion_tuned
    got = load_model(tmp_path / "out" / "tiny-seed3" / "model.json")
    assert got.fusion.to_dict() == model.fusion.to_dict() and got.fusion_tuned
    assert got.fit_stats == json.loads(json.dumps(model.fit_stats))
    s = read_session(f["walk"])
    direct = evaluate_run(s, run_methods(s, model, ["imu", "ekf-smart"], model.fusion))
    res = json.loads((tmp_path / "out" / "tiny-seed3" / "results.json").read_text())
    assert res["paths"]["walk"]["methods"] == json.loads(json.dumps(direct["methods"]))
    assert res["tuning"] == json.loads(json.dumps({k: r.to_dict() for k, r in tuned.items()}))
    assert res["config"]["tuned_on"] == "calibration"


def test_a_batch_killed_half_way_continues_and_reruns_only_the_unfinished(data: Path,
                                                                          tmp_path: Path):
    """The batch process is SIGKILLed once half its recordings are complete; the restart runs
    only the others (counted) and writes the table of an uninterrupted run, byte for byte."""
    import os
    import signal
    import subprocess
    import sys
    import time

    n = 6
    spec = data / "kill.toml"
    spec.write_text(f"""
[batch]
name = "kill"
methods = {METHODS}
[model]
file = "model.json"
[[inputs]]
scenario = "tiny.toml"
first_seed = 0
n_seeds = {n}
""", encoding="utf-8")
    ref = tmp_path / "ref"
    run_batch(spec, ref, workers=1, processes=False, progress=False)
    out = tmp_path / "out"
    code = ("import sys; from pocketnav.batch import run_batch; "
            "run_batch(sys.argv[1], sys.argv[2], workers=1, processes=False, progress=False)")
    p = subprocess.Popen([sys.executable, "-c", code, str(spec), str(out)],
                         start_new_session=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    def complete() -> int:
        # recording folders in place; pathlib's "*" also matches the hidden temporary sibling
        # (csvio.atomic_dir) whose manifest is written just before it is moved into place
        return sum(not m.parent.name.startswith(".") for m in out.glob("*/manifest.json"))

    t0 = time.perf_counter()
    while p.poll() is None and time.perf_counter() - t0 < 300:
        if complete() >= n // 2:
            break
        time.sleep(0.02)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    done = complete()
    assert 0 < done < n and not (out / "table.csv").exists()  # killed half-way
    doc = run_batch(spec, out, workers=1, processes=False, progress=False)
    assert (doc["counts"]["run"], doc["counts"]["reused"]) == (n - done, done)
    assert doc["counts"]["attempts"] == n - done  # the complete ones were not started again
    for f in ("table.csv", "summary.csv"):
        assert (out / f).read_bytes() == (ref / f).read_bytes(), f


def test_a_seed_split_into_its_walks_tasks_is_the_one_of_one_simulate(data: Path, tmp_path: Path):
    """The walks of a seed are simulated by tasks apart from its calibration (sim_walk): the
    session folders (kept) are byte for byte those one ``simulate`` call writes, and 1 worker and
    2 give byte-identical tables and recording folders."""
    from pocketnav.sim import load_scenario, simulate

    spec = parse_spec({"batch": {"name": "split", "methods": ["imu", "ekf-smart"],
                                 "keep_sessions": True},
                       "inputs": [{"scenario": "tiny.toml", "seeds": [3, 4]}]}, "sim.toml", data)
    outs = {}
    for w in (1, 2):
        outs[w] = tmp_path / f"w{w}"
        doc = run_batch(spec, outs[w], workers=w, processes=False, progress=False)
        assert doc["counts"]["failed"] == 0
    for seed in (3, 4):
        direct = simulate(load_scenario(data / "tiny.toml"), tmp_path / f"direct{seed}", seed=seed)
        got = outs[2] / f"tiny-seed{seed}" / "sessions"
        assert sorted(p.name for p in got.iterdir()) == sorted(direct)
        for name, folder in direct.items():
            files = sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file())
            assert files == sorted(p.relative_to(got / name) for p in (got / name).rglob("*")
                                   if p.is_file())
            for f in files:
                assert (got / name / f).read_bytes() == (folder / f).read_bytes(), (name, f)
    for f in ("table.csv", "summary.csv", "tiny-seed3/rows.json", "tiny-seed3/walk/metrics.json",
              "tiny-seed4/results.json"):
        assert (outs[1] / f).read_bytes() == (outs[2] / f).read_bytes(), f
    assert not (outs[2] / ".batch" / "work" / "tiny-seed3").exists()
