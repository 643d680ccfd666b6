"""pocketnav.jit: numba's on-disk cache filled by several processes at once keeps every signature's
own code, a save is one locked step with the data written before the index, and every kernel of
the package is declared through it."""

from __future__ import annotations

import fcntl
import importlib
import os
import pickle
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import pocketnav
from pocketnav import jit

SRC = Path(pocketnav.__file__).resolve().parent

KERNEL = """
from pocketnav.jit import njit


@njit(cache=True)
def f(x):
    return x * 2 + 1
"""

# A child compiles f for one argument type with numba's index write slowed down by SLOW_S, so that
# the saves of the children overlap: without a lock, each reads the index before another writes it.
CHILD = """
import sys, time
from numba.core import caching
sys.path.insert(0, sys.argv[1])
slow_s = float(sys.argv[3])
save_index = caching.IndexDataCacheFile._save_index
def slow_save_index(self, overloads):
    time.sleep(slow_s)
    save_index(self, overloads)
caching.IndexDataCacheFile._save_index = slow_save_index
import kern
arg = {"int": 2, "float": 2.5, "complex": 2 + 1j}[sys.argv[2]]
print(kern.f(arg))
"""

CHECK = """
import sys
sys.path.insert(0, sys.argv[1])
import kern
print(kern.f(2), kern.f(2.5), kern.f(2 + 1j), sum(kern.f.stats.cache_hits.values()),
      sum(kern.f.stats.cache_misses.values()))
"""


def _index(folder: Path) -> dict:
    (index,) = (folder / "__pycache__").glob("kern.f-*.nbi")
    with index.open("rb") as fh:
        pickle.load(fh)  # numba's version
        _stamp, overloads = pickle.loads(fh.read())
    return overloads


def test_three_processes_compiling_three_signatures_at_once_keep_each_its_own_code(
        tmp_path: Path) -> None:
    (tmp_path / "kern.py").write_text(KERNEL)
    env = {**os.environ, "PYTHONPATH": str(SRC.parent)}
    env.pop("NUMBA_CACHE_DIR", None)  # the cache next to kern.py, in tmp_path
    children = [subprocess.Popen([sys.executable, "-c", CHILD, str(tmp_path), kind, "1.0"],
                                 env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True) for kind in ("int", "float", "complex")]
    outs = [c.communicate(timeout=240) for c in children]
    assert [c.returncode for c in children] == [0, 0, 0], [err for _, err in outs]
    assert [out.strip() for out, _ in outs] == ["5", "6.0", "(5+2j)"]

    overloads = _index(tmp_path)
    assert len(overloads) == 3, "a save lost another process's entry"
    assert len(set(overloads.values())) == 3, "two signatures share one data file"
    check = subprocess.run([sys.executable, "-c", CHECK, str(tmp_path)], env=env,
                           capture_output=True, text=True, timeout=240)
    assert check.returncode == 0, check.stderr
    # every signature's own code, loaded from the cache (3 hits, nothing compiled again)
    assert check.stdout.split() == ["5", "6.0", "(5+2j)", "3", "0"]


def test_a_save_holds_the_lock_and_writes_the_data_before_the_index_names_it(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    files = jit.SharedIndexDataCacheFile(str(tmp_path), "kern.f-1.py311", ("stamp", 1))
    files.save("key-a", b"code a")
    seen: list[tuple[bool, bool]] = []
    save_data = jit.SharedIndexDataCacheFile._save_data

    def spy(self: jit.SharedIndexDataCacheFile, name: str, data: object) -> None:
        fd = os.open(self.lock_path, os.O_RDWR)  # another open file: another process's view
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            locked = False
        except BlockingIOError:
            locked = True
        finally:
            os.close(fd)
        seen.append((locked, "key-b" in self._load_index()))
        save_data(self, name, data)

    monkeypatch.setattr(jit.SharedIndexDataCacheFile, "_save_data", spy)
    files.save("key-b", b"code b")
    assert seen == [(True, False)]  # locked, and the index did not name key-b yet
    index = files._load_index()
    assert set(index) == {"key-a", "key-b"} and len(set(index.values())) == 2
    assert files.load("key-a") == b"code a" and files.load("key-b") == b"code b"


def test_a_stale_index_is_replaced_and_the_data_files_it_names_are_never_overwritten(
        tmp_path: Path) -> None:
    """Two versions of one source saving into one cache (a module edited while processes that
    imported it run): neither loads the other's code, and neither overwrites a data file that the
    index on disk names, which the other version's processes load."""
    old = jit.SharedIndexDataCacheFile(str(tmp_path), "kern.f-1.py311", ("old source", 1))
    old.save("key-a", b"old code")
    new = jit.SharedIndexDataCacheFile(str(tmp_path), "kern.f-1.py311", ("new source", 2))
    assert new.load("key-a") is None  # the source changed: the old entry is not loaded
    data_of_old = sorted(tmp_path.glob("kern.f-1.py311.*.nbc"))
    assert len(data_of_old) == 1
    new.save("key-a", b"new code")  # the same key, for the new source
    assert old._load_data(data_of_old[0].name) == b"old code"  # not overwritten
    assert old.load("key-a") is None  # the index is the new source's now
    assert new.load("key-a") == b"new code"
    assert len(list(tmp_path.glob("kern.f-1.py311.*.nbc"))) == 2  # its own file, not the old one
    # the old version saves again (its processes still run): the new index's file is left alone
    old.save("key-a", b"old code")
    assert old.load("key-a") == b"old code" and new.load("key-a") is None
    new.save("key-b", b"new code b")
    assert new.load("key-b") == b"new code b" and old.load("key-a") is None


def test_njit_takes_no_signatures() -> None:
    with pytest.raises(TypeError, match="no signatures"):
        jit.njit("float64(float64)")


def test_every_kernel_of_the_package_is_declared_through_pocketnav_jit() -> None:
    """No module but pocketnav.jit imports numba's njit or jit, and every cached dispatcher in
    the package caches through SharedCache."""
    from numba.core.caching import NullCache
    from numba.core.dispatcher import Dispatcher

    offenders = []
    for path in SRC.rglob("*.py"):
        text = path.read_text()
        if path.name != "jit.py" and any(s in text for s in (
                "from numba import njit", "from numba import jit", "numba.njit", "numba.jit")):
            offenders.append(str(path.relative_to(SRC)))
    assert offenders == []

    cached = 0
    for info in pkgutil.walk_packages([str(SRC)], "pocketnav."):
        if info.name.startswith(("pocketnav.cli", "pocketnav.service", "pocketnav.view")):
            continue  # no kernels; their imports (uvicorn, typer) are not needed here
        module = importlib.import_module(info.name)
        for value in vars(module).values():
            if isinstance(value, Dispatcher) and value.__module__ == info.name:
                if not isinstance(value._cache, NullCache):
                    assert isinstance(value._cache, jit.SharedCache), (info.name, value)
                    cached += 1
    assert cached >= 60  # the package's cached kernels were found (89 declarations in src)


def test_the_loops_of_the_four_filters_share_one_index_and_each_keeps_its_own_entry() -> None:
    """The case that failed CI: the filters' loops are one closure, one numba index file."""
    from pocketnav.fusion import _kernels as K

    paths = {loop._cache._cache_file._index_path for loop in K.LOOPS.values()}
    assert len(paths) == 1
    assert all(isinstance(loop._cache, jit.SharedCache) for loop in K.LOOPS.values())

