"""``njit``: numba's ``njit`` whose on-disk cache (``cache=True``) several processes can fill at once.

Every compiled kernel of the package is declared with :func:`njit` from here, never with
``numba.njit`` (``tests/test_jit.py`` checks it). Processes compile into one cache all the time:
the compile-ahead child next to its parent (:mod:`pocketnav.fusion.ahead`), the batch's Dask
workers, the test suite's workers, two commands started together on a fresh install.

numba's own cache is not safe for that (numba issue #4807). It keeps one index file per function,
mapping each compiled signature (and closure value) to a numbered data file. Its ``save`` reads
the index, picks the first free number, writes the index, and only then writes the data file:

* two processes saving two signatures of one function at once both read the same index and both
  pick number 1. The index written last keeps one of the two signatures, and data file 1 holds the
  code written last, which need not be that signature's. Every later run then loads one
  signature's machine code for another. ``tests/test_jit.py`` shows the lost entry every time
  with three processes whose index writes are slowed down. It is the likely cause of CI's failure
  on ``a1f2f25``, which was not reproduced: the four filter loops share one index
  (:data:`pocketnav.fusion._kernels.LOOPS`), several processes were compiling them, and a filter
  loop ended with ``SystemError: CPUDispatcher(...) returned a result with an exception set`` in
  every later run. A swap of two loops with one signature could as well give a wrong number;
* a process killed between the two writes leaves an index that names a data file it never wrote.
  A data file left by an earlier version of the source then loads as this one's;
* two versions of the source at once (a module edited while processes that imported it run, a
  package upgraded under a running batch): numba reads another source's index as empty, so a
  process of one version saves into data file 1, which the other version's index on disk names,
  and the other version's processes then load this one's machine code (for good, if the saving
  process dies before it writes its index). A save here never takes a number the index on disk
  names, whatever source it was written for.

:class:`SharedCache` saves under an exclusive lock on the index (``fcntl.flock`` on
``<index>.lock``, which the kernel releases when a process dies). It reads the index again inside
the lock, writes the data file first and the index last, so an index only ever names data already
written for its key. Loading is numba's own: every file is replaced atomically, so a reader sees
either the old index or the new one. Where ``fcntl`` does not exist (Windows), the order still
holds but the lock does not, and concurrent first runs should be avoided there.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import pickle
from collections.abc import Callable, Iterator
from typing import Any

import numba
from numba.core.caching import FunctionCache, IndexDataCacheFile

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]


@contextlib.contextmanager
def exclusive(path: str) -> Iterator[None]:
    """Hold an exclusive ``flock`` on ``path`` (created if missing) for the ``with`` block; a
    no-op where ``fcntl`` does not exist."""
    if fcntl is None:  # pragma: no cover - Windows
        yield
        return
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


class SharedIndexDataCacheFile(IndexDataCacheFile):
    """numba's index and data files, saved under a lock with the data before the index."""

    @property
    def lock_path(self) -> str:
        """The file whose lock serialises the saves of this function's cache."""
        return self._index_path + ".lock"

    def _index_on_disk(self) -> tuple[Any, dict[Any, str]]:
        """The index on disk as ``(source stamp, {key: data file})``, whatever source it was
        written for (numba's ``_load_index`` gives nothing for another source's); ``(None, {})``
        without one, or for another numba version's (whose pickle may not load)."""
        try:
            with open(self._index_path, "rb") as f:
                if pickle.load(f) != self._version:
                    return None, {}
                stamp, overloads = pickle.loads(f.read())
        except FileNotFoundError:
            return None, {}
        return stamp, overloads

    def save(self, key: Any, data: Any) -> None:
        """Save a cache entry: under the lock, read the index, write the data to the key's file
        (its own, or the first number the index on disk does not name, whatever source it was
        written for: a process of another version of the source still loads those), then the
        index if it changed."""
        with exclusive(self.lock_path):
            stamp, on_disk = self._index_on_disk()
            overloads = dict(on_disk) if stamp == self._source_stamp else {}
            data_name = overloads.get(key)
            if data_name is None:
                taken = set(on_disk.values())
                data_name = next(name for name in map(self._data_name, itertools.count(1))
                                 if name not in taken)
            self._save_data(data_name, data)
            if overloads.get(key) != data_name:
                overloads[key] = data_name
                self._save_index(overloads)


class SharedCache(FunctionCache):
    """numba's per-function cache with :class:`SharedIndexDataCacheFile` as its files."""

    def __init__(self, py_func: Callable[..., Any]) -> None:
        super().__init__(py_func)
        self._cache_file = SharedIndexDataCacheFile(
            cache_path=self._cache_path, filename_base=self._impl.filename_base,
            source_stamp=self._impl.locator.get_source_stamp())


def njit(fn: Callable[..., Any] | None = None, *, cache: bool = False,
         **options: Any) -> Any:
    """``numba.njit(**options)``, lazily compiled; with ``cache=True`` the dispatcher caches to
    disk through :class:`SharedCache` (what ``numba.njit(cache=True)`` does with numba's own
    cache). Used bare (``@njit``) or with keywords (``@njit(cache=True, inline=...)``); eager
    signatures are not taken, since they would compile before the cache is in place."""

    def wrap(py_func: Callable[..., Any]) -> Any:
        dispatcher = numba.njit(**options)(py_func)
        if cache:
            dispatcher._cache = SharedCache(py_func)  # what Dispatcher.enable_caching sets
        return dispatcher

    if fn is None:
        return wrap
    if not callable(fn):
        raise TypeError("pocketnav.jit.njit takes no signatures: it compiles on first call")
    return wrap(fn)
