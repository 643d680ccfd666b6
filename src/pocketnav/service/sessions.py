"""The service's sessions: one :class:`~pocketnav.live.Tracker` each, a per-client token, the
limits, and the checkpoint of every session to ``--state-dir`` after each batch.

A session file ``<state-dir>/<id>.json`` holds the session's id, the SHA-256 of its token (never
the token), its batch count and the tracker's checkpoint; it is rewritten atomically (a
temporary sibling and a rename) after each batch, so a killed service leaves every session at
its last acknowledged batch. On start, every session file in the folder is restored.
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
from pocketnav.live.tracker import load_source
from pocketnav.model import PositioningModel
from pocketnav.venue.model import Venue

SESSION_FORMAT = "pocketnav-live-session"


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
    _tokens: float = 0.0
    _t_refill: float = field(default_factory=time.monotonic)

    def state(self) -> dict[str, Any]:
        return {"id": self.id, "method": self.tracker.method, "status": self.tracker.status,
                "batches": self.batches, "rejected_late": self.tracker.rejected_late,
                "closed": self.closed, "estimate": self.tracker.estimate()}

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
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("format") != SESSION_FORMAT:
            raise InputError("not a pocketnav live session file", path)
        tr = Tracker.restore(json.dumps(doc["tracker"]).encode(), self.source,
                             self.source_sha256)
        s = LiveSession(doc["id"], doc["token_sha256"], tr, int(doc["batches"]),
                        _tokens=float(self.limits.burst))
        self.sessions[s.id] = s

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
            s = LiveSession(sid, _digest(token), tr, _tokens=float(self.limits.burst))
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

    def save(self, s: LiveSession) -> None:
        """Write the session's file atomically (no-op without a state folder)."""
        if self.state_dir is None:
            return
        path = self.state_dir / f"{s.id}.json"
        if s.closed:
            path.unlink(missing_ok=True)
            return
        doc = {"format": SESSION_FORMAT, "version": 1, "id": s.id,
               "token_sha256": s.token_sha256, "batches": s.batches,
               "tracker": json.loads(s.tracker.checkpoint())}
        atomic_write_text(path, json.dumps(doc, separators=(",", ":")))
