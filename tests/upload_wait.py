"""Waiting for a background upload (POST .../uploads answers 202): by its events or by polling."""
from __future__ import annotations

import json
import time
from typing import Callable, Iterator

import httpx


def sse(lines: Iterator[str]) -> Iterator[tuple[str, dict, str]]:
    """(event, data, id) for each server-sent event in a stream of text lines."""
    kind, data, ident = "message", [], ""
    for line in lines:
        if line == "":
            if data:
                yield kind, json.loads("\n".join(data)), ident
            kind, data = "message", []
        elif line.startswith(":"):
            continue
        else:
            field, _, value = line.partition(":")
            value = value[1:] if value.startswith(" ") else value
            if field == "event":
                kind = value
            elif field == "data":
                data.append(value)
            elif field == "id":
                ident = value


def events(base: str, upload_id: int, headers: dict | None = None, timeout: float = 120) -> list[tuple[str, dict]]:
    """Every event of the upload until done or failed (a real HTTP stream)."""
    out = []
    with httpx.stream("GET", f"{base}/v1/uploads/{upload_id}/events", headers=headers,
                      timeout=httpx.Timeout(timeout, read=30)) as r:
        assert r.status_code == 200, r.read()
        assert r.headers["content-type"].startswith("text/event-stream")
        for kind, data, _ in sse(r.iter_lines()):
            out.append((kind, data))
            if kind in ("done", "failed"):
                break
    return out


def finished(get: Callable[[str], dict], upload_id: int, timeout: float = 120) -> dict:
    """Poll GET /v1/uploads/{id} (`get(path)` returns its JSON) until the upload has ended."""
    deadline = time.monotonic() + timeout
    while True:
        doc = get(f"/v1/uploads/{upload_id}")
        if doc["state"] != "started":
            return doc
        assert time.monotonic() < deadline, f"upload {upload_id} still running after {timeout} s"
        time.sleep(0.1)
