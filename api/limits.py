"""Request body bounds as plain ASGI middleware (before FastAPI parses anything): at most
`max_bytes` (413), all of it within `timeout_s` of the request's start (408), so a client
that sends headers and then trickles or stalls holds a connection for seconds, not forever."""
from __future__ import annotations

import asyncio
import json


class BodyLimit:
    def __init__(self, app, max_bytes: int, timeout_s: float = 30.0):
        self.app = app
        self.max_bytes = max_bytes
        self.timeout_s = timeout_s

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_bytes:
            return await self._refuse(send, 413, "too_large", f"request body exceeds {self.max_bytes} bytes")
        # Without a (truthful) Content-Length, read the body up to the limit first, then
        # hand it to the app; 4 MiB in memory is cheap and the app parses it whole anyway.
        chunks, size, more = [], 0, True
        loop = asyncio.get_running_loop()
        deadline = loop.time() + self.timeout_s
        while more:
            try:
                message = await asyncio.wait_for(receive(), max(0.0, deadline - loop.time()))
            except asyncio.TimeoutError:
                return await self._refuse(send, 408, "body_timeout",
                                          f"request body not received within {self.timeout_s:g} s")
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > self.max_bytes:
                return await self._refuse(send, 413, "too_large", f"request body exceeds {self.max_bytes} bytes")
            chunks.append(chunk)
            more = message.get("more_body", False)
        body = b"".join(chunks)
        sent = False

        async def replay():
            nonlocal sent
            if sent:
                return await receive()
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}

        return await self.app(scope, replay, send)

    @staticmethod
    async def _refuse(send, status: int, code: str, detail: str):
        # Connection: close, since the rest of the body may still be on its way.
        payload = json.dumps({"error": code, "detail": detail, "issues": []}).encode()
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(payload)).encode()), (b"connection", b"close")]})
        await send({"type": "http.response.body", "body": payload})
