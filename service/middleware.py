"""ASGI middleware that guards the API before any route runs: keys, admission, body size, metrics.

Each works on the raw ASGI messages, so it acts before the multipart body is read: a request
without a key, a synchronous request past the queue, or a body past the limit costs the
server nothing but the bytes it has already received.
"""
from __future__ import annotations

import hashlib
import hmac
import json
import time
from collections.abc import Awaitable, Callable

Scope = dict
Message = dict
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

#: routes that answer without a key (load balancers and orchestrators probe them)
PUBLIC_PATHS = ("/healthz",)
#: the synchronous endpoints, whose requests hold a worker slot while the client waits
SYNC_PATHS = ("/v1/quadmesh", "/v1/fields")


async def send_error(send: Send, status: int, code: str, detail: str, headers: dict[str, str] | None = None) -> None:
    """The service's error body ``{"error", "detail"}`` as a complete ASGI response."""
    body = json.dumps({"error": code, "detail": detail}).encode()
    raw = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    raw += [(k.lower().encode(), v.encode()) for k, v in (headers or {}).items()]
    await send({"type": "http.response.start", "status": status, "headers": raw})
    await send({"type": "http.response.body", "body": body})


def header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope.get("headers", ()):
        if key == name:
            return value.decode("latin-1")
    return None


def owner_of(key: str) -> str:
    """The stable, non-secret id a key's jobs are stored under."""
    return hashlib.sha256(key.encode()).hexdigest()[:16]


class ApiKeys:
    """With keys configured, every route but PUBLIC_PATHS needs ``Authorization: Bearer KEY`` or ``X-API-Key``.

    Keys are compared in constant time; the caller's owner id goes to ``scope["state"]["owner"]``.
    """

    def __init__(self, app: ASGIApp, keys: list[str]):
        self.app, self.keys = app, [k.encode() for k in keys]

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or not self.keys or scope["path"] in PUBLIC_PATHS:
            return await self.app(scope, receive, send)
        given = header(scope, b"x-api-key")
        auth = header(scope, b"authorization")
        if given is None and auth and auth[:7].lower() == "bearer ":
            given = auth[7:].strip()
        matched = None
        for key in self.keys:  # every key is compared, so the time does not say which one nearly matched
            if given is not None and hmac.compare_digest(key, given.encode()):
                matched = key
        if matched is None:
            detail = "This service needs an API key: send 'Authorization: Bearer KEY' or 'X-API-Key: KEY'." if given is None \
                else "The API key is not valid."
            return await send_error(send, 401, "unauthorized", detail, {"WWW-Authenticate": "Bearer"})
        scope.setdefault("state", {})["owner"] = owner_of(matched.decode())
        return await self.app(scope, receive, send)


class SyncAdmission:
    """At most ``capacity`` synchronous requests in the service at once; the next gets 503 with Retry-After.

    The count is taken before the body is read, so a flood of uploads is refused at once
    instead of filling the server's threads; each request's arrival time goes to
    ``scope["state"]["arrived"]`` so its time limit counts from then.
    """

    def __init__(self, app: ASGIApp, capacity: int, retry_after_s: int):
        self.app, self.capacity, self.retry_after_s = app, capacity, retry_after_s
        self.inside = 0

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        scope.setdefault("state", {})["arrived"] = time.monotonic()
        if scope["method"] != "POST" or scope["path"] not in SYNC_PATHS:
            return await self.app(scope, receive, send)
        if self.inside >= self.capacity:
            return await send_error(
                send, 503, "busy", f"All {self.capacity} places for synchronous requests are taken; retry shortly, "
                "or submit the mesh to POST /v1/jobs.", {"Retry-After": str(self.retry_after_s), "Connection": "close"})
        self.inside += 1
        try:
            await self.app(scope, receive, send)
        finally:
            self.inside -= 1


class BodyLimit:
    """Refuses a request body past ``limit`` bytes with 413, counting as it streams (chunked bodies too).

    A declared Content-Length past the limit is refused before reading; otherwise reading stops
    at the limit, the route sees the end of the body, and whatever it answers is replaced by the 413.
    """

    def __init__(self, app: ASGIApp, limit: int):
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        detail = f"The request body is larger than the limit of {self.limit} bytes."
        length = header(scope, b"content-length")
        if length is not None and length.isdigit() and int(length) > self.limit:
            return await send_error(send, 413, "upload_too_large", detail, {"Connection": "close"})
        received = 0
        exceeded = False
        started = False

        async def limited_receive() -> Message:
            nonlocal received, exceeded
            if exceeded:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.limit:
                    exceeded = True
                    return {"type": "http.request", "body": b"", "more_body": False}
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if exceeded:
                if not started:
                    started = True
                    await send_error(send, 413, "upload_too_large", detail, {"Connection": "close"})
                return
            started = started or message["type"] == "http.response.start"
            await send(message)

        await self.app(scope, limited_receive, guarded_send)
        if exceeded and not started:
            await send_error(send, 413, "upload_too_large", detail, {"Connection": "close"})


class RequestMetrics:
    """Counts requests by method, route template and status, and observes their latency."""

    def __init__(self, app: ASGIApp, metrics):
        self.app, self.metrics = app, metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        started = time.perf_counter()
        status = 500

        async def recording_send(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, recording_send)
        finally:
            route = scope.get("route")
            template = getattr(route, "path", None) or "unmatched"
            self.metrics.requests.labels(scope["method"], template, str(status)).inc()
            self.metrics.request_seconds.labels(scope["method"], template).observe(time.perf_counter() - started)
