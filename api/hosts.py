"""Host header checking (against DNS rebinding) and what counts as a loopback address.

A page on evil.example whose name an attacker re-points at 127.0.0.1 can make a browser send
requests to a service on loopback; those requests carry `Host: evil.example`, so refusing
unknown Host names closes that door. Plain ASGI middleware (Starlette's TrustedHostMiddleware
splits `[::1]:8000` on its first colon and answers in plain text, not the API's error shape).
"""
from __future__ import annotations

import ipaddress
import json


def normalise_host(host: str) -> str:
    """`Example.COM.` -> `example.com`, `[::1]` -> `::1`: the form Host names are compared in."""
    host = host.strip().lower().rstrip(".")
    return host[1:-1] if host.startswith("[") and host.endswith("]") else host


def host_of(header: str) -> str:
    """The name in a Host header value, without its port."""
    header = header.strip()
    if header.startswith("["):  # [v6]:port
        end = header.find("]")
        return normalise_host(header[:end + 1]) if end > 0 else ""
    if header.count(":") == 1:
        header = header.split(":", 1)[0]
    return normalise_host(header)


def is_loopback(host: str) -> bool:
    host = normalise_host(host)
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a name other than localhost, or "" (every interface)


class AllowedHosts:
    def __init__(self, app, hosts: list[str]):
        self.app = app
        self.hosts = frozenset(normalise_host(h) for h in hosts)

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        raw = [v for k, v in scope.get("headers") or [] if k == b"host"]
        header = raw[0].decode("latin-1") if len(raw) == 1 else ""
        if host_of(header) in self.hosts:
            return await self.app(scope, receive, send)
        if scope["type"] == "websocket":
            return await send({"type": "websocket.close", "code": 1008})
        shown = header[:100] if len(raw) == 1 else ("none" if not raw else "several")
        detail = (f"Host {shown!r} is not served here; allowed: {', '.join(sorted(self.hosts))} "
                  "(gcs serve --allowed-host NAME)")
        payload = json.dumps({"error": "bad_host", "detail": detail,
                              "issues": [{"loc": "header.host", "msg": "not an allowed host name"}]}).encode()
        await send({"type": "http.response.start", "status": 400,
                    "headers": [(b"content-type", b"application/json"),
                                (b"content-length", str(len(payload)).encode())]})
        await send({"type": "http.response.body", "body": payload})
