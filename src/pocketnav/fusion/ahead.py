"""Compile ahead: a method's WLS and filter kernels compiled in a second process while this one
runs the IMU block (a first run with an empty numba cache, on a machine with two or more cores).

A first ``pocketnav track`` compiles every kernel it uses, one after the other: the IMU block's
(the attitude UKF, the PDR), then the GMM ranging's, the WLS fixes' and the filter loop's. The
last two do not depend on the IMU block's results, only on their argument types, so
:func:`start` hands them (:func:`kernels_of`) to a child process (:data:`CHILD`) that compiles
them by signature into numba's on-disk cache (``cache=True``), and :func:`wait` (called by
:func:`pocketnav.fusion.methods.prepare_inputs` before the WLS fixes and by
:func:`~pocketnav.fusion.methods.run_methods` before the filters) waits for the ones needed
next: this process then loads them from the cache instead of compiling them. The compiled code
is the same whichever process compiled it, so every result is too.

Nothing is started when the kernels are already in the cache (a warm run), with fewer than two
usable cores, or with ``POCKETNAV_COMPILE_AHEAD=0``. A child that fails or is still running after
:data:`WAIT_S` changes nothing but the time: this process compiles what it does not find. A child
still running when this process exits is terminated, and one whose parent was killed (so that
no exit ran) ends by itself within :data:`ORPHAN_POLL_S`. The two processes can save into one
function's cache at once, and a save cut short leaves the cache as it was, because
:mod:`pocketnav.jit` saves under a lock and writes the data before the index names it.
"""

from __future__ import annotations

import atexit
import gc
import os
import select
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

WAIT_S = 300.0
"""Longest wait for the child in :func:`wait`, s."""

ORPHAN_POLL_S = 0.2
"""How often the child checks that its parent still runs, s."""

PARENT_ENV = "POCKETNAV_AHEAD_PARENT"
"""Environment variable of the child: its parent's process id."""

ENV = "POCKETNAV_COMPILE_AHEAD"
"""Environment variable: ``0`` turns compiling ahead off."""

CHILD = "import sys; from pocketnav.fusion.ahead import compile_kernels; compile_kernels(sys.argv[1:])"
"""The child's program (its arguments: the kernels' names; it prints each name once compiled)."""

_child: subprocess.Popen[bytes] | None = None
_pending: set[str] = set()


def kernels() -> dict[str, tuple[Any, tuple[Any, ...]]]:
    """Name -> (dispatcher, argument types) of every kernel that can be compiled ahead: the
    signature each is called with (``tests/fusion/test_ahead.py`` checks them against a run)."""
    from importlib import import_module

    from numba import types

    from pocketnav.fusion import _kernels as K
    from pocketnav.imu import _kernels as imu_k
    from pocketnav.rss import _gmm_map

    wls = import_module("pocketnav.rss.wls")  # the package exports a function of that name

    f64, i64, b = types.float64, types.int64, types.boolean
    f1, f2, f3 = (types.Array(f64, n, "C") for n in (1, 2, 3))
    r1 = types.Array(f64, 1, "C", readonly=True)  # the Steps record's arrays are read-only
    i1 = types.Array(i64, 1, "C")
    b2 = types.Array(b, 2, "C")
    loop = (f1, f2, f64, f1, f2, f3, b2, f1, f1, i1, f2, i1, f1, f1)
    table: dict[str, tuple[Any, tuple[Any, ...]]] = {
        "pdr": (imu_k.pdr_kernel, (r1, r1, f1, f64, f64, f64, f64, f64, f64, f64)),
        "wls": (wls._wls_csr, (i1, i1, f1, f1, f1, f1, f1, f1, b, i64, i64, f64, f64, f64, f64, b)),
        "gmm": (_gmm_map._map_kernel, (f2, f2, f1, f64, i64, i64)),
        "rts": (K.rts, (f2, f3, f1, f1, f1)),
    }
    for mode, fn in K.LOOPS.items():
        table[f"loop{mode}"] = (fn, loop)
    return table


def kernels_of(spec: Any) -> list[str]:
    """The kernels of a method (a :class:`pocketnav.fusion.methods.MethodSpec`) that a child
    compiles while this process runs the IMU block, in the order they are called: the PDR
    kernel, the WLS fixes' and the filter loop's (and the smoother's). The rest of the IMU block
    stays in this process, which needs it first, but the PDR kernel is the block's last call: the
    child has it in the cache long before this process, busy with the attitude UKF, reaches it,
    and it evens the two shares (the child's became the shorter when the filter loop's covariance
    algebra was written out; docs/first_run.md). The tightly-coupled loops stay here too (which
    of the two runs depends on the configuration), and so does the GMM map's: with it in the
    child, the child's share (its imports, the GMM map, WLS and the filter loop) was the longer
    one, and a cold ``track`` of a replica path waited for it (``benchmarks/first_run_pairs.py``:
    12.98 -> 12.19 s at the median of 3 alternated pairs, lower in each). :func:`kernels` still
    offers ``"gmm"`` by name. A method with nothing else for the child (the PDR alone) starts
    none."""
    from pocketnav.fusion import _kernels as K

    names = []
    if spec.source != "none":
        names.append("wls")
    loop = {"paper": K.PAPER, "heading-bias": K.HEADING_BIAS}.get(spec.filter)
    if loop is not None:
        names.append(f"loop{loop}")
        if spec.smoother == "rts":
            names.append("rts")
    return ["pdr", *names] if names else names


def is_cached(name: str) -> bool:
    """Whether kernel ``name`` of :func:`kernels` is in numba's cache for its signature (read
    from the cache's index, as the dispatcher's first call would)."""
    disp, sig = kernels()[name]
    cache = disp._cache
    key = cache._index_key(sig, disp.targetctx.codegen())
    return key in cache._cache_file._load_index()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def start(names: Sequence[str]) -> bool:
    """Start compiling the kernels ``names`` (of :func:`kernels`) that are not in the cache, in a
    child process; returns whether one was started (see the module docstring for when not)."""
    global _child
    if _child is not None or os.environ.get(ENV, "1") == "0" or _cores() < 2 \
            or not sys.executable or os.name != "posix":
        return False
    try:
        missing = [nm for nm in names if not is_cached(nm)]
    except Exception:  # noqa: BLE001 - numba's cache internals changed: compile in this process
        return False
    if not missing:
        return False
    src = str(Path(__file__).resolve().parents[2])  # the pocketnav package's parent folder
    path = os.environ.get("PYTHONPATH")
    env = {**os.environ, "PYTHONPATH": src if not path else src + os.pathsep + path,
           PARENT_ENV: str(os.getpid())}
    try:
        _child = subprocess.Popen([sys.executable, "-c", CHILD, *missing], env=env, bufsize=0,
                                  stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                  stderr=subprocess.DEVNULL)
    except OSError:
        return False
    _pending.update(missing)
    atexit.register(_stop)
    return True


def wait(names: Sequence[str] | None = None) -> None:
    """Wait until the child started by :func:`start` has compiled ``names`` (default: all it
    was given), at most :data:`WAIT_S` in all; no-op without a child or for names it was not
    given."""
    global _child
    if _child is None:
        return
    want = set(_pending if names is None else names) & _pending
    deadline = time.monotonic() + WAIT_S
    out = _child.stdout
    assert out is not None
    while want:
        left = deadline - time.monotonic()
        if left <= 0 or not select.select([out], [], [], left)[0]:
            return  # still compiling: this process compiles what it needs, the child stops at exit
        line = out.readline()
        if not line:  # the child has finished (or failed: this process compiles the rest)
            _child.wait()
            _child = None
            _pending.clear()
            return
        done = line.decode().strip()
        _pending.discard(done)
        want.discard(done)
    if not _pending:
        _child.wait()
        _child = None


def _stop() -> None:
    if _child is not None and _child.poll() is None:
        _child.terminate()
        try:
            _child.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            _child.kill()


def compile_kernels(names: Sequence[str]) -> None:
    """Compile the kernels ``names`` into numba's cache (the child's work). The child ends as
    soon as its parent is gone (killed, so its exit could not terminate it): nobody waits for its
    kernels, and a later run compiles what it did not save."""
    parent = int(os.environ.get(PARENT_ENV, os.getppid()))  # the parent may be gone already

    def orphaned() -> None:
        while os.getppid() == parent:
            time.sleep(ORPHAN_POLL_S)
        os._exit(0)  # a save cut short leaves the cache as it was (pocketnav.jit)

    threading.Thread(target=orphaned, daemon=True).start()  # LLVM's compile releases the GIL
    table = kernels()
    for nm in names:
        disp, sig = table[nm]
        disp.compile(sig)
        print(nm, flush=True)
    # the child exits next (its parent waits for that): spare the interpreter's exit the full
    # collections over numba's objects (as pocketnav.cli.main does for the program)
    gc.freeze()
