"""Reader registry: the contract every registered reader passes on a small real excerpt (or a
generated session folder), sniffing, errors, registration, and `pocketnav info` through it."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from conftest import SHARED_DATA, data_dir
from pocketnav.cli import main
from pocketnav.errors import ConfigError, InputError
from pocketnav.info import summarize
from pocketnav.readers import (
    PENDING,
    Reader,
    find_reader,
    load_session,
    readers,
    register,
    unregister,
)
from pocketnav.records import ImuLog, Landmarks, WifiScans
from pocketnav.session import Session, new_meta, read_session, write_session

FIX = Path(__file__).resolve().parents[1] / "fixtures" / "getsensordata"


def _session_folder(tmp: Path) -> Path:
    t = np.arange(0.0, 20.0, 0.01)
    acc = np.column_stack([0.1 * np.sin(t), np.zeros_like(t), np.full_like(t, 9.81)])
    s = Session(meta=new_meta(name="gen"), imu=ImuLog(t, acc, np.zeros((len(t), 3))))
    s.wifi["phone"] = WifiScans([1.0, 1.0, 2.0], [0, 0, 1], ["a", "b", "a"], [-60.0, -70.0, -65.0])
    s.landmarks = Landmarks([0.5, 19.0], [0.0, 10.0], [0.0, 0.0])
    return write_session(s, tmp / "gen_session")


def _head(src: Path, dst: Path, n: int) -> None:
    with src.open("rb") as fi, dst.open("wb") as fo:
        for i, line in enumerate(fi):
            if i >= n:
                break
            fo.write(line)


def _oxford_excerpt(tmp: Path) -> Path | None:
    walks = sorted((SHARED_DATA / "oxford_steps").rglob("accelerometer.csv"))
    if not walks:
        return None
    d = tmp / "oxford_walk"
    d.mkdir()
    _head(walks[0], d / "accelerometer.csv", 4000)  # 10-20 s at 200-400 Hz
    _head(walks[0].parent / "stepcounter.csv", d / "stepcounter.csv", 4000)
    return d


def _sp_sw_har_excerpt(tmp: Path) -> Path | None:
    data = SHARED_DATA / "sp_sw_har" / "DATA"
    files = sorted(data.glob("s*/s*_*_sp.csv"))
    if not files:
        return None
    d = tmp / "sp_sw_har" / "DATA"
    (d / files[0].parent.name).mkdir(parents=True)
    shutil.copy(data / "executions_info.csv", d / "executions_info.csv")
    dst = d / files[0].parent.name / files[0].name
    _head(files[0], dst, 600)
    return dst


def _rtt_hku_excerpt(tmp: Path) -> Path | None:
    scene = SHARED_DATA / "rtt_hku" / "raw_data" / "Library"
    walks = sorted(scene.glob("*/[0-9][0-9][0-9].csv"))
    if not walks:
        return None
    d = tmp / "rtt_hku" / "raw_data" / "Library"
    (d / walks[0].parent.name).mkdir(parents=True)
    shutil.copy(scene / "AP_idx_Library.csv", d / "AP_idx_Library.csv")
    dst = d / walks[0].parent.name / walks[0].name
    _head(walks[0], dst, 80)
    return dst


def _ble_tetam_excerpt(tmp: Path) -> Path | None:
    src = SHARED_DATA / "ble_tetam"
    tracks = sorted((src / "trk").glob("straight_0*.mbd"))
    if not tracks:
        return None
    d = tmp / "ble_tetam"
    (d / "cnf").mkdir(parents=True)
    (d / "trk").mkdir()
    shutil.copy(src / "cnf" / "tetam.dev", d / "cnf" / "tetam.dev")
    dst = d / "trk" / tracks[0].name
    _head(tracks[0], dst, 300)
    return dst


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path | None]:
    tmp = tmp_path_factory.mktemp("readers")
    return {
        "session-folder": _session_folder(tmp),
        "getsensordata": FIX / "trial21_window.txt",
        "oxford_steps": _oxford_excerpt(tmp),
        "sp_sw_har": _sp_sw_har_excerpt(tmp),
        "rtt_hku": _rtt_hku_excerpt(tmp),
        "ble_tetam": _ble_tetam_excerpt(tmp),
    }


def test_every_registered_reader_has_a_contract_input(inputs):
    names = {r.name for r in readers()}
    assert {"session-folder", "getsensordata"} <= names
    missing = names - set(inputs)
    assert not missing, f"add a contract input for reader(s) {missing}"


_REAL = pytest.mark.realdata


@pytest.mark.parametrize("name", ["session-folder", "getsensordata",
                                  pytest.param("oxford_steps", marks=_REAL),
                                  pytest.param("sp_sw_har", marks=_REAL),
                                  pytest.param("rtt_hku", marks=_REAL),
                                  pytest.param("ble_tetam", marks=_REAL)])
def test_reader_contract(inputs, name, tmp_path):
    reg = {r.name: r for r in readers()}
    assert name in reg, f"reader {name} not registered (pending: {PENDING})"
    path = inputs[name]
    if path is None:
        data_dir(name)  # skips (fails when CI is set) when the dataset folder is missing
        pytest.fail(f"{SHARED_DATA / name} is there but holds no file for the {name} excerpt")
    r = reg[name]
    assert r.sniff(path) is True
    for other, p in inputs.items():
        if other != name and p is not None:
            assert r.sniff(p) is False, f"{name} sniffs {other}'s input"
    assert find_reader(path).name == name
    s = load_session(path)
    assert isinstance(s, Session)
    assert s.imu is not None or s.wifi
    assert s.t_end_s > s.t_start_s
    # records are valid: the session writes and reads back in the project's own format
    back = read_session(write_session(s, tmp_path / "rt"))
    if s.imu is not None:
        np.testing.assert_array_equal(back.imu.t_s, s.imu.t_s)
    summarize(s)  # what `pocketnav info` prints


def test_unknown_format_lists_the_known_ones(tmp_path):
    p = tmp_path / "x.bin"
    p.write_bytes(b"\x00\x01hello")
    with pytest.raises(InputError) as ei:
        load_session(p)
    for r in readers():
        assert r.name in str(ei.value)
    with pytest.raises(InputError, match="not found"):
        load_session(tmp_path / "missing")


def test_register_custom_reader(tmp_path):
    p = tmp_path / "walk.mine"
    p.write_text("mine")
    folder = _session_folder(tmp_path)
    reader = Reader("mine", lambda q: Path(q).suffix == ".mine", lambda q: read_session(folder),
                    "my format")
    register(reader)
    try:
        assert find_reader(p).name == "mine"
        assert load_session(p).name == "gen"
        with pytest.raises(ConfigError, match="already registered"):
            register(reader)
        register(reader, replace=True)
        with pytest.raises(ConfigError):
            register(object())  # type: ignore[arg-type]
    finally:
        unregister("mine")
    assert "mine" not in {r.name for r in readers()}


def test_info_cli_reads_a_getsensordata_logfile(capsys):
    assert main(["info", str(FIX / "trial21_window.txt"), "--json"]) == 0
    out = capsys.readouterr().out
    assert '"trial21_window"' in out and '"ble"' in out


def test_every_builtin_reader_module_is_registered():
    from pocketnav import readers as reg

    readers()
    assert PENDING == []
    names = {r.name for r in readers()}
    assert len(names) >= len(reg._BUILTIN_MODULES)


@pytest.mark.parametrize("exc", [ModuleNotFoundError("No module named 'pocketnav.readers.rtt_hku'",
                                                     name="pocketnav.readers.rtt_hku"),
                                 ImportError("a dependency of the reader is missing")])
def test_a_builtin_reader_that_fails_to_import_fails(monkeypatch, exc):
    """A missing or broken built-in reader module raises: it is never left out silently."""
    from pocketnav import readers as reg

    real = reg.importlib.import_module

    def fake(name, *a, **k):
        if name == "pocketnav.readers.rtt_hku":
            raise exc
        return real(name, *a, **k)

    monkeypatch.setattr(reg.importlib, "import_module", fake)
    monkeypatch.setattr(reg, "_BUILTINS_LOADED", False)
    monkeypatch.setattr(reg, "_REGISTRY", [])
    with pytest.raises(ImportError):
        reg.readers()
    assert "rtt_hku" not in reg.PENDING
