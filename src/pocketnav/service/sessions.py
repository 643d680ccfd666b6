"""The service's sessions: one :class:`~pocketnav.live.Tracker` each, a per-client token, the
limits, and the checkpoint of every session to ``--state-dir`` after each batch.

A session's checkpoint is two files, so that a batch costs what it carries and not what the
session holds:

``<state-dir>/<id>.log``
    Append-only, one JSON line per accepted batch, in order: ``{"b": k, "lines": text}`` or
    ``{"b": k, "records": [...]}``, the batch as it was posted. Nothing is ever rewritten.
``<state-dir>/<id>.json``
    Small, rewritten atomically (a temporary sibling and a rename) after the batch's line is
    appended: the session id, the SHA-256 of its token (never the token), its batch count, the
    log's length in bytes at that count, the tracker's late-record count and the checkpoint of
    the tracker as it was created (its configuration, no records).

The state file is the commit: a service killed after appending a batch's line but before the
rename leaves a log longer than the state says (or a torn last line); restoring reads the log
up to the recorded length only, so every session comes back at its last acknowledged batch. On
start, every session in the folder is restored by feeding its logged batches to a new tracker
without running the pipeline between them (the tracker is a function of its batches) and
running it once at the end. Version 1 files (the whole tracker checkpoint in ``<id>.json``,
rewritten after every batch) are still read.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import secrets
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pocketnav.csvio import atomic_write_text, file_sha256
from pocketnav.errors import InputError
from pocketnav.live import Tracker
from pocketnav.model import PositioningModel
from pocketnav.readers.getsensordata import READ_TYPES
from pocketnav.venue.model import Venue
from pocketnav.venue.source import load_source

SESSION_FORMAT = "pocketnav-live-session"
SESSION_VERSION = 2


@dataclass(frozen=True)
class Limits:
    """What one request and one client may ask for (``docs/service.md``)."""

    max_body_bytes: int = 2_000_000
    max_records: int = 50_000
    max_sessions: int = 256
    batches_per_s: float = 50.0
    burst: int = 100


class HttpError(InputError):
    """Bad input with the HTTP status the service answers it with."""

    def __init__(self, message: str, status: int):
        super().__init__(message)
        self.status = status


class LimitError(HttpError):
    """A size or rate limit was exceeded (413 or 429)."""


class AuthError(HttpError):
    """Unknown session (404), a missing (401) or wrong (403) token, a closed session (409)."""


def _digest(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


@dataclass
class LiveSession:
    id: str
    token_sha256: str
    tracker: Tracker
    batches: int = 0
    version: int = 0  # bumped on every change of the estimate (the event stream polls it)
    closed: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock)
    config: dict[str, Any] | None = None  # the tracker's checkpoint at creation (no records)
    log_bytes: int = 0  # the length of the batch log at ``batches``
    base: int = 0  # batches already in ``config`` (a migrated version 1 session), not logged
    refused_on_restore: list[str] = field(default_factory=list)  # logged batches refused on restore
    _tokens: float = 0.0
    _t_refill: float = field(default_factory=time.monotonic)

    def state(self) -> dict[str, Any]:
        tr = self.tracker
        return {"id": self.id, "method": tr.method, "status": tr.status,
                "batches": self.batches, "rejected_late": tr.rejected_late,
                "skipped_lines": {k: v for k, v in tr.counts.items() if k not in READ_TYPES},
                "closed": self.closed, "estimate": tr.estimate(),
                **({"refused_on_restore": self.refused_on_restore}
                   if self.refused_on_restore else {})}

    def take_rate(self, limits: Limits) -> None:
        now = time.monotonic()
        self._tokens = min(float(limits.burst),
                           self._tokens + (now - self._t_refill) * limits.batches_per_s)
        self._t_refill = now
        if self._tokens < 1.0:
            raise LimitError(f"more than {limits.batches_per_s:g} batches per second on this "
                             "session: slow down", 429)
        self._tokens -= 1.0


class SessionStore:
    """Every session of one service: creation, look-up with its token, persistence."""

    def __init__(self, source_path: Path, state_dir: Path | None = None,
                 limits: Limits = Limits()):
        self.source_path = Path(source_path)
        self.source: Venue | PositioningModel = load_source(self.source_path)
        self.source_sha256 = file_sha256(self.source_path)
        self.kind = "venue" if isinstance(self.source, Venue) else "model"
        self.default_method = "fused" if self.kind == "venue" else "ekf-smart"
        self.state_dir = None if state_dir is None else Path(state_dir)
        self.limits = limits
        self.sessions: dict[str, LiveSession] = {}
        self._lock = threading.Lock()
        if self.state_dir is not None:
            self.state_dir.mkdir(parents=True, exist_ok=True)
            for p in sorted(self.state_dir.glob("*.json")):
                self._restore(p)

    def _restore(self, path: Path) -> None:
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError(f"cannot read a live session file: {exc}", path) from None
        if not isinstance(doc, dict) or doc.get("format") != SESSION_FORMAT:
            raise InputError("not a pocketnav live session file", path)
        if doc.get("version") not in (1, SESSION_VERSION):
            raise InputError(f"live session file version {doc.get('version')!r}; this "
                             f"pocketnav reads versions 1 and {SESSION_VERSION}", path)
        blob = json.dumps(doc["tracker"]).encode()
        tr = Tracker.restore(blob, self.source, self.source_sha256)
        s = LiveSession(doc["id"], doc["token_sha256"], tr, int(doc["batches"]),
                        _tokens=float(self.limits.burst))
        if doc["version"] == SESSION_VERSION:
            s.config, s.log_bytes = doc["tracker"], int(doc["log_bytes"])
            s.base = int(doc["base_batches"])
            self._replay_log(s, path.with_suffix(".log"))
            tr.rejected_late = int(doc["rejected_late"])
        self.sessions[s.id] = s

    def _replay_log(self, s: LiveSession, log: Path) -> None:
        """Feed the logged batches ``s.base + 1 .. s.batches`` (the log up to ``s.log_bytes``)
        to the session's new tracker, run it once, and cut off what the state never
        acknowledged."""
        try:
            raw = b""
            if s.log_bytes or log.exists():
                with log.open("rb") as f:
                    raw = f.read(s.log_bytes)
        except OSError as exc:
            raise InputError(f"cannot read the session's batch log: {exc}", log) from None
        lines = raw.split(b"\n")[:-1] if raw else []
        if len(raw) != s.log_bytes or len(lines) != s.batches - s.base:
            raise InputError(f"the batch log holds {len(lines)} whole batches in "
                             f"{len(raw)} bytes; the session file expects "
                             f"{s.batches - s.base} in {s.log_bytes}", log)
        for k, ln in enumerate(lines, start=s.base + 1):
            try:
                rec = json.loads(ln)
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise InputError(f"not a JSON batch: {exc}", log, k - s.base) from None
            where = f"batch {k}"
            if not isinstance(rec, dict) or rec.get("b") != k:
                raise InputError(f"expected batch {k} ({{\"b\": {k}, ...}})", log, k - s.base)
            try:
                if "lines" in rec:
                    s.tracker.feed_lines(rec["lines"], where, refuse_late=True, update=False)
                else:
                    s.tracker.feed(rec["records"], where, refuse_late=True, update=False)
            except InputError as exc:
                # a batch an older pocketnav accepted and this one's arrival checks refuse: it
                # is left out (a refused batch changes nothing) and named in the session's state
                s.refused_on_restore.append(str(exc))
        s.tracker.refresh()
        if log.exists():  # what follows the acknowledged batches was never answered
            with log.open("ab") as f:
                f.truncate(s.log_bytes)

    def create(self, method: str | None, meta: dict[str, Any], anchors: Any,
               reorder_s: float | None) -> tuple[LiveSession, str]:
        from pocketnav.live.records import REORDER_S

        with self._lock:
            if len([s for s in self.sessions.values() if not s.closed]) \
                    >= self.limits.max_sessions:
                raise LimitError(f"the service holds {self.limits.max_sessions} open sessions "
                                 "(its limit): close one first", 429)
            tr = Tracker(self.source, method or self.default_method, anchors=anchors,
                         meta=meta, reorder_s=REORDER_S if reorder_s is None else reorder_s,
                         source_sha256=self.source_sha256)
            sid = secrets.token_hex(8)
            token = secrets.token_urlsafe(24)
            tr.name = f"session {sid}"
            s = LiveSession(sid, _digest(token), tr, _tokens=float(self.limits.burst),
                            config=json.loads(tr.checkpoint()))  # before any record
            self.sessions[sid] = s
        self.save(s)
        return s, token

    def get(self, sid: str, token: str | None) -> LiveSession:
        s = self.sessions.get(sid)
        if s is None:
            raise AuthError(f"no session {sid[:40]!r} (create one with POST /sessions)", 404)
        if not token:
            raise AuthError("this session needs its token: 'Authorization: Bearer <token>' "
                            "(or ?token= on the event stream)", 401)
        if not hmac.compare_digest(_digest(token), s.token_sha256):
            raise AuthError("this token is not the one of this session (sessions are kept "
                            "apart per client)", 403)
        return s

    def save(self, s: LiveSession, batch: str | list[Any] | None = None) -> None:
        """Checkpoint the session (module docstring; no-op without a state folder): append
        ``batch``, the batch just accepted as batch ``s.batches``, to its log, then write the
        small state file atomically. A closed session's files are removed."""
        if self.state_dir is None:
            return
        path = self.state_dir / f"{s.id}.json"
        log = path.with_suffix(".log")
        if s.closed:
            path.unlink(missing_ok=True)
            log.unlink(missing_ok=True)
            return
        if s.config is None:  # a session restored from a version 1 file: one full rewrite,
            # whose checkpoint holds every batch so far (this one too), then an empty log
            s.config, s.log_bytes, s.base, batch = self._migrate(s, log), 0, s.batches, None
        if batch is not None:
            key = "lines" if isinstance(batch, str) else "records"
            line = json.dumps({"b": s.batches, key: batch}, separators=(",", ":"),
                              allow_nan=False).encode() + b"\n"
            try:
                with log.open("ab") as f:
                    f.truncate(s.log_bytes)  # a line of a batch that failed to commit
                    f.write(line)
            except OSError as exc:
                raise InputError(f"cannot append to the session's batch log: {exc}",
                                 log) from None
            s.log_bytes += len(line)
        doc = {"format": SESSION_FORMAT, "version": SESSION_VERSION, "id": s.id,
               "token_sha256": s.token_sha256, "batches": s.batches,
               "log_bytes": s.log_bytes, "base_batches": s.base,
               "rejected_late": s.tracker.rejected_late,
               "tracker": s.config}
        atomic_write_text(path, json.dumps(doc, separators=(",", ":")))

    def _migrate(self, s: LiveSession, log: Path) -> dict[str, Any]:
        """A version 1 session as version 2: its whole checkpoint becomes the configuration
        and the log starts empty (its released and pending records are in the checkpoint)."""
        atomic_write_text(log, "")
        blob: dict[str, Any] = json.loads(s.tracker.checkpoint())
        return blob
