"""``pocketnav replay LOGFILE --to URL``: play a recorded GetSensorData logfile into the service.

The logfile's lines are cut into batches of ``batch_s`` seconds of AppTs (the header lines go
first, with the first batch); batch ``k`` is posted when ``(t_k - t_0) / speed`` seconds of wall
time have passed since the start (``speed`` 1 = real time, 10 = ten times faster; 0 = as fast as
the service answers). Each post's round trip, from sending the batch to receiving its estimate,
is recorded. The session is closed at the end; the result lists the latencies and the final
estimate.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pocketnav.csvio import read_bytes
from pocketnav.errors import InputError
from pocketnav.readers.getsensordata_site import decode_text


def logfile_batches(path: Path, batch_s: float = 1.0) -> list[tuple[float, str]]:
    """``(t_rel_s, text)`` per batch of a logfile (module docstring)."""
    if not batch_s > 0:
        raise InputError(f"--batch-s must be > 0, got {batch_s!r}")
    text = decode_text(read_bytes(path, "a GetSensorData text logfile"))
    header: list[str] = []
    timed: list[tuple[float, str]] = []
    for ln in text.splitlines():
        s = ln.strip()
        if not s:
            continue
        if s.startswith("%"):
            header.append(s)
            continue
        f = s.split(";")
        try:
            timed.append((float(f[1]), s))
        except (IndexError, ValueError):
            timed.append((timed[-1][0] if timed else 0.0, s))  # the service will name it
    if not timed:
        raise InputError("no sensor line to replay", path)
    t0 = timed[0][0]
    out: list[tuple[float, list[str]]] = [(0.0, list(header))]
    for t, s in timed:
        k = int((t - t0) // batch_s) if t >= t0 else 0
        while len(out) <= k:
            out.append(((len(out)) * batch_s, []))
        out[k][1].append(s)
    return [(t, "\n".join(lines)) for t, lines in out if lines]


@dataclass
class ReplayResult:
    session: str
    posted: int = 0
    errors: list[str] = field(default_factory=list)
    latency_s: list[float] = field(default_factory=list)
    final: dict[str, Any] = field(default_factory=dict)


def replay(path: Path, url: str, speed: float = 10.0, batch_s: float = 1.0,
           method: str | None = None, client: Any = None,
           stop_after: int | None = None, session: tuple[str, str] | None = None,
           close: bool = True, on_batch: Callable[[int, dict[str, Any]], None] | None = None,
           deadline: float | None = None) -> ReplayResult:
    """Replay ``path`` into the service at ``url`` (module docstring).

    ``client``: an ``httpx.Client`` (default: a new one on ``url``); ``session``: an existing
    ``(id, token)`` to continue instead of creating one; ``stop_after``: post only that many
    batches (the kill-and-restart test); ``close``: close the session at the end;
    ``deadline``: a ``time.perf_counter()`` value after which no further batch is posted (a
    load test bounded in time; the session is still closed when ``close``)."""
    import httpx

    if not speed >= 0:
        raise InputError(f"--speed must be >= 0, got {speed!r}")
    batches = logfile_batches(Path(path), batch_s)
    own = client is None
    c = httpx.Client(base_url=url.rstrip("/"), timeout=60.0) if own else client
    try:
        if session is None:
            r = c.post("/sessions", json={} if method is None else {"method": method})
            if r.status_code != 201:
                raise InputError(f"{url}: creating a session answered {r.status_code}: "
                                 f"{r.text[:200]}")
            sid, token = r.json()["id"], r.json()["token"]
        else:
            sid, token = session
        head = {"Authorization": f"Bearer {token}", "Content-Type": "text/plain"}
        res = ReplayResult(sid)
        done = int(c.get(f"/sessions/{sid}/estimate", headers=head).json()["batches"]) \
            if session is not None else 0
        start = time.perf_counter() - (batches[done][0] / speed if speed > 0 and done < len(
            batches) else 0.0)
        for k in range(done, len(batches) if stop_after is None else
                       min(len(batches), done + stop_after)):
            t_rel, text = batches[k]
            if deadline is not None and time.perf_counter() >= deadline:
                break
            if speed > 0:
                wait = start + t_rel / speed - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
            t = time.perf_counter()
            r = c.post(f"/sessions/{sid}/batches", content=text.encode(), headers=head)
            res.latency_s.append(time.perf_counter() - t)
            res.posted += 1
            if r.status_code != 200:
                res.errors.append(f"batch {k + 1}: {r.status_code} {r.text[:200]}")
            elif on_batch is not None:
                on_batch(k, r.json())
        if close:
            r = c.delete(f"/sessions/{sid}", headers=head)
            if r.status_code != 200:
                res.errors.append(f"close: {r.status_code} {r.text[:200]}")
            else:
                res.final = r.json()
        return res
    except httpx.HTTPError as exc:
        raise InputError(f"{url}: {type(exc).__name__}: {exc}") from None
    finally:
        if own:
            c.close()


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port nothing listens on now (for a test or load-test server)."""
    import socket

    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def start_server(venue: Path, port: int, state_dir: Path | None = None,
                 timeout_s: float = 60.0) -> Any:
    """``pocketnav serve`` in a child process on 127.0.0.1 (the load and restart tests); returns
    the ``subprocess.Popen`` once ``/health`` answers (InputError if it does not in time)."""
    import os
    import subprocess
    import sys

    import httpx

    cmd = [sys.executable, "-c", "from pocketnav.cli import main; raise SystemExit(main())",
           "serve", "--venue", str(venue), "--port", str(port)]
    if state_dir is not None:
        cmd += ["--state-dir", str(state_dir)]
    proc = subprocess.Popen(cmd, env=os.environ.copy(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            raise InputError(f"pocketnav serve exited with {proc.returncode}: "
                             f"{proc.stderr.read().decode()[-500:] if proc.stderr else ''}")
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=1.0).status_code == 200:
                return proc
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    proc.kill()
    raise InputError(f"pocketnav serve did not answer on port {port} within {timeout_s:g} s")
