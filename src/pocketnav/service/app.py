"""The positioning service: an ASGI app (FastAPI) over :class:`pocketnav.live.Tracker`.

Routes (``docs/service.md``; the OpenAPI schema is served at ``/openapi.json``):

``POST /sessions``                 create a session: ``{"id", "token", "method", ...}``
``POST /sessions/{id}/batches``    a sensor batch: GetSensorData lines (``text/plain``) or JSON
``GET /sessions/{id}/estimate``    the current estimate and the session's state
``GET /sessions/{id}/track``       the track of the records so far (after close: the batch track)
``GET /sessions/{id}/events``      Server-Sent Events: one ``data:`` estimate per change
``GET /sessions/{id}/view``        the live map page (needs :mod:`pocketnav.view`, else 501)
``DELETE /sessions/{id}``          close: release every held record, final estimate
``GET /venue/plan``                the floor plan a map draws (:func:`plan_of`)
``GET /health``                    liveness

Every session route needs the session's token (``Authorization: Bearer <token>``, or
``?token=`` where a browser cannot set headers). Bad input gets a 4xx with the reason in
``detail``, in the readers' words: 400 unreadable body, 401/403 token, 404 unknown session,
409 time going backwards / closed session, 413 too large, 415 content type, 422 invalid
records, 429 rate or session limit.
"""

from __future__ import annotations

import asyncio
import gc
import importlib
import json
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import FastAPI, Request
from fastapi.responses import HTMLResponse, JSONResponse, StreamingResponse

from pocketnav import __version__
from pocketnav.errors import InputError, PocketnavError
from pocketnav.fusion.methods import TABLE
from pocketnav.live.tracker import LateRecordsError
from pocketnav.records import Anchors
from pocketnav.service.sessions import (
    AuthError,
    HttpError,
    LimitError,
    Limits,
    LiveSession,
    SessionStore,
)
from pocketnav.service.warmup import warm_up
from pocketnav.venue.track import CAUSAL

EVENT_POLL_S = 0.02
"""How often an event stream looks for a new estimate, s."""

_BATCH_BODY = {"requestBody": {"required": True, "content": {
    "text/plain": {"schema": {"type": "string", "description": "GetSensorData lines"}},
    "application/json": {"schema": {"type": "object", "properties": {
        "records": {"type": "array", "items": {"type": "object"}}}, "required": ["records"]}}}}}
_CREATE_BODY = {"requestBody": {"required": False, "content": {"application/json": {"schema": {
    "type": "object", "properties": {
        "method": {"type": "string"}, "reorder_s": {"type": "number"},
        "meta": {"type": "object"},
        "anchors": {"type": "array", "items": {"type": "object", "properties": {
            "id": {"type": "string"}, "x_m": {"type": "number"}, "y_m": {"type": "number"},
            "floor": {"type": "integer"}}}}}}}}}}


def _error(status: int, detail: str) -> JSONResponse:
    return JSONResponse({"detail": detail}, status_code=status)


def _token(request: Request) -> str | None:
    auth = request.headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip()
    return request.query_params.get("token")


async def _body(request: Request, limit: int) -> bytes:
    n = request.headers.get("content-length")
    if n is not None and n.isdigit() and int(n) > limit:
        raise LimitError(f"body of {n} bytes; the limit is {limit} bytes per request", 413)
    out = bytearray()
    async for chunk in request.stream():
        out += chunk
        if len(out) > limit:
            raise LimitError(f"body of more than {limit} bytes; the limit is {limit} bytes per "
                             "request", 413)
    return bytes(out)


def _json(raw: bytes, what: str) -> Any:
    try:
        return json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise HttpError(f"{what}: the body is not UTF-8", 400) from None
    except json.JSONDecodeError as exc:
        raise HttpError(f"{what}: not valid JSON ({exc.msg} at line {exc.lineno} column "
                        f"{exc.colno})", 400) from None


def _anchors(doc: Any) -> Anchors | None:
    if doc is None:
        return None
    if not isinstance(doc, list) or not all(isinstance(a, dict) for a in doc):
        raise InputError("anchors: expected a list of {id, x_m, y_m, floor}")
    try:
        return Anchors(np.array([str(a["id"]) for a in doc], dtype=str),
                       np.array([float(a["x_m"]) for a in doc]),
                       np.array([float(a["y_m"]) for a in doc]),
                       np.array([int(a.get("floor", 0)) for a in doc]))
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"anchors: expected id, x_m, y_m (and floor) in each ({exc})") from None


def _view() -> Any:
    """:mod:`pocketnav.view` (the map, built apart), or the reason it cannot be had."""
    try:
        return importlib.import_module("pocketnav.view")
    except ImportError as exc:
        return exc


def plan_of(store: SessionStore) -> dict[str, Any]:
    """The plan a map draws (``docs/service.md``): :func:`pocketnav.view.plan_of` of the venue
    or model file when :mod:`pocketnav.view` is there (else its frame and no floors, with the
    reason in ``note``), plus ``live``: what the service runs."""
    view = _view()
    plan: dict[str, Any]
    try:
        if isinstance(view, ImportError) or not hasattr(view, "plan_of"):
            raise InputError(f"no floor plan: pocketnav.view.plan_of is not installed ({view})")
        plan = dict(view.plan_of(store.source_path))
    except PocketnavError as exc:
        doc = json.loads(store.source_path.read_text(encoding="utf-8"))
        plan = {"format": None, "kind": store.kind, "source": str(store.source_path),
                "frame": doc.get("frame") if store.kind == "venue" else None, "floors": [],
                "note": str(exc)}
    methods = list(CAUSAL) if store.kind == "venue" else \
        [n for n, s in TABLE.items() if s.causal]
    plan["live"] = {"source_kind": store.kind, "name": store.source_path.stem,
                    "methods": methods, "default_method": store.default_method,
                    "pocketnav": __version__, "source_sha256": store.source_sha256}
    return plan


def create_app(source_path: str | Path, state_dir: str | Path | None = None,
               limits: Limits = Limits(), warm: bool = True) -> FastAPI:
    """The service on one venue or model file, checkpointing to ``state_dir`` when given. With
    ``warm`` (the default) a tracker of the default method first runs on synthetic input
    (:mod:`pocketnav.service.warmup`), so that no client's batch meets the first compile; what
    it reached is in ``/health`` (``warm_up``)."""
    store = SessionStore(Path(source_path), None if state_dir is None else Path(state_dir),
                         limits)
    warmed = warm_up(store.source, store.default_method) if warm else None
    gc.collect()  # what the service holds from here on (imports, the venue, restored sessions,
    gc.freeze()  # the warm-up's compiled state) leaves the collector's generations: a full
    # collection no longer walks it (measured: the collector's share of a stream's CPU halved)
    app = FastAPI(title="pocketnav positioning service", version=__version__,
                  description="Live indoor positioning sessions over HTTP (docs/service.md).")
    app.state.store = store

    @app.exception_handler(PocketnavError)
    async def _pocketnav_error(request: Request, exc: PocketnavError) -> JSONResponse:
        status = 409 if isinstance(exc, LateRecordsError) else getattr(exc, "status", 422)
        return _error(status, str(exc))

    @app.get("/health")
    def health() -> dict[str, Any]:
        return {"ok": True, "sessions": len(store.sessions), "kind": store.kind,
                "warm_up": warmed}

    @app.get("/venue/plan")
    def venue_plan() -> dict[str, Any]:
        return plan_of(store)

    @app.post("/sessions", status_code=201, openapi_extra=_CREATE_BODY)
    async def create_session(request: Request) -> JSONResponse:
        raw = await _body(request, 1_000_000)
        doc = _json(raw, "session") if raw.strip() else {}
        if not isinstance(doc, dict):
            raise InputError("session: expected a JSON object")
        method, meta, reorder = doc.get("method"), doc.get("meta") or {}, doc.get("reorder_s")
        if method is not None and not isinstance(method, str):
            raise InputError("session: 'method' expected a string")
        if not isinstance(meta, dict):
            raise InputError("session: 'meta' expected an object")
        if reorder is not None and (isinstance(reorder, bool)
                                    or not isinstance(reorder, int | float)):
            raise InputError("session: 'reorder_s' expected a number")
        s, token = store.create(method, meta, _anchors(doc.get("anchors")), reorder)
        return JSONResponse({"id": s.id, "token": token, "method": s.tracker.method,
                             "reorder_s": s.tracker.buffer.reorder_s,
                             "events": f"/sessions/{s.id}/events"}, status_code=201)

    @app.post("/sessions/{sid}/batches", openapi_extra=_BATCH_BODY)
    async def post_batch(sid: str, request: Request) -> Any:
        s = store.get(sid, _token(request))
        raw = await _body(request, limits.max_body_bytes)
        ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
        where = f"batch {s.batches + 1}"
        if ctype in ("text/plain", ""):
            try:
                text = raw.decode("utf-8")
            except UnicodeDecodeError:
                raise HttpError(f"{where}: GetSensorData lines must be UTF-8 text", 400) from None
            n = text.count("\n") + 1
            payload: Any = text
        elif ctype == "application/json":
            doc = _json(raw, where)
            recs = doc.get("records") if isinstance(doc, dict) else doc
            if not isinstance(recs, list):
                raise InputError(f"{where}: expected {{\"records\": [...]}} or a JSON list")
            n, payload = len(recs), recs
        else:
            return _error(415, f"content type {ctype!r}: send text/plain (GetSensorData "
                               "lines) or application/json")
        if n > limits.max_records:
            raise LimitError(f"{where}: {n} records; the limit is {limits.max_records} per "
                             "batch", 413)
        return await asyncio.to_thread(_apply, s, payload, where)

    def _apply(s: LiveSession, payload: Any, where: str) -> dict[str, Any]:
        with s.lock:
            if s.closed:
                raise AuthError(f"session {s.id} is closed", 409)
            s.take_rate(limits)
            if isinstance(payload, str):
                got = s.tracker.feed_lines(payload, where, refuse_late=True)
            else:
                got = s.tracker.feed(payload, where, refuse_late=True)
            s.batches += 1
            s.version += 1
            store.save(s, payload)
            return got | s.state()

    @app.get("/sessions/{sid}/estimate")
    def get_estimate(sid: str, request: Request) -> dict[str, Any]:
        return store.get(sid, _token(request)).state()

    @app.get("/sessions/{sid}/track")
    def get_track(sid: str, request: Request) -> dict[str, Any]:
        s = store.get(sid, _token(request))
        with s.lock:
            tr = s.tracker.track()
        fl = tr.extra.get("floor")
        return {"method": tr.method, "t_s": tr.t_s.tolist(), "x_m": tr.x_m.tolist(),
                "y_m": tr.y_m.tolist(),
                "floor": None if fl is None else fl.astype(int).tolist()}

    @app.delete("/sessions/{sid}")
    def close_session(sid: str, request: Request) -> dict[str, Any]:
        s = store.get(sid, _token(request))
        with s.lock:
            if not s.closed:
                s.tracker.finish()
                s.closed = True
                s.version += 1
                store.save(s)
            return s.state()

    @app.get("/sessions/{sid}/events")
    async def events(sid: str, request: Request) -> StreamingResponse:
        s = store.get(sid, _token(request))

        async def stream() -> AsyncIterator[str]:
            seen = -1
            while True:
                if s.version != seen:
                    seen = s.version
                    est = s.tracker.estimate()
                    if est is not None:
                        yield f"data: {json.dumps(est, allow_nan=False)}\n\n"
                    if s.closed:
                        yield "event: closed\ndata: {}\n\n"
                        return
                if await request.is_disconnected():
                    return
                await asyncio.sleep(EVENT_POLL_S)

        return StreamingResponse(stream(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-store"})

    @app.get("/sessions/{sid}/view", response_class=HTMLResponse)
    def view(sid: str, request: Request) -> Any:
        token = _token(request)
        store.get(sid, token)
        page = getattr(_view(), "live_page_html", None)  # the map lives in pocketnav.view
        if page is None:
            return _error(501, "the live page needs pocketnav.view.live_page_html, which this "
                               f"installation does not have ({_view()})")
        return HTMLResponse(page(plan_of(store), f"/sessions/{sid}/events?token={token}"))

    return app
