"""Property tests: random garbage and truncated files give only pocketnav's own errors."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pocketnav.errors import PocketnavError
from pocketnav.session import read_session, write_session

from helpers import small_session

_TEMPLATE = Path(tempfile.mkdtemp(prefix="pn-template-")) / "s"
write_session(small_session(duration_s=3.0), _TEMPLATE)
FILES = ["imu_phone.csv", "wifi_phone.csv", "wifi_watch.csv", "anchors.csv", "landmarks.csv",
         "meta.json"]


def _try_read(folder: Path) -> None:
    try:
        read_session(folder)
    except PocketnavError as exc:
        assert str(exc)  # a message, and it is ours
    # anything else propagates and fails the test


def _copy() -> Path:
    d = Path(tempfile.mkdtemp(prefix="pn-prop-")) / "s"
    shutil.copytree(_TEMPLATE, d)
    return d


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(FILES), data=st.binary(max_size=400))
def test_random_bytes_in_any_file(name: str, data: bytes) -> None:
    d = _copy()
    (d / name).write_bytes(data)
    _try_read(d)
    shutil.rmtree(d.parent)


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(FILES), frac=st.floats(0.0, 1.0))
def test_truncated_files(name: str, frac: float) -> None:
    d = _copy()
    raw = (d / name).read_bytes()
    (d / name).write_bytes(raw[: int(len(raw) * frac)])
    _try_read(d)
    shutil.rmtree(d.parent)


_cell = st.one_of(st.text(max_size=8), st.sampled_from(["nan", "inf", "-inf", "1e999", "", "-0", "1,2",
                                                        '"', "0x10", "1e-400", "  3 "]),
                  st.floats(allow_nan=True, allow_infinity=True).map(repr))


@settings(max_examples=80, deadline=None)
@given(name=st.sampled_from(FILES[:-1]), line=st.integers(0, 40), cells=st.lists(_cell, max_size=9))
def test_garbage_line_inserted(name: str, line: int, cells: list[str]) -> None:
    d = _copy()
    lines = (d / name).read_text().splitlines()
    lines.insert(min(line, len(lines)), ",".join(cells))
    (d / name).write_text("\n".join(lines) + "\n")
    _try_read(d)
    shutil.rmtree(d.parent)
