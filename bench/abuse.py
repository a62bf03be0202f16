"""Abuse bench: the reproductions of docs/api.md "Bounds" against a real `gcs serve`, with
what each costs now (status, time, size) printed as a table. Timing lives here, never in tests.

    python bench/abuse.py                 # starts a server on 127.0.0.1 (free port, temp data dir)
    python bench/abuse.py --plots 70 --slow-bodies 200

Clients on different loopback addresses (127.0.0.2, 127.0.0.3) stand for different clients.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import random
import socket
import time
from pathlib import Path

import httpx

from load import serve

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def example(which: str = "ex1a", **changes) -> dict:
    return {**json.loads((EXAMPLES / f"{which}.json").read_text()), **changes}


def huge_arcs() -> dict:
    d = example(unit_m=1e5)
    d["pursuer"] = {**d["pursuer"], "speed": 300 / 1e5, "min_turn_radius": 10}
    d["target"] = {**d["target"], "speed": 50 / 1e5}
    return d


def crowded(seed: int) -> dict:
    """64 airspaces between pursuer and target, the largest search the schema allows."""
    rng = random.Random(seed)
    d = example("ex2b", time_budget_s=10, name=f"crowded-{seed}")
    d["airspaces"] = [{"x": rng.uniform(-5, 30), "y": rng.uniform(-5, 30), "radius": rng.uniform(0.3, 1.5)}
                      for _ in range(64)]
    return d


def client(url: str, host: str = "127.0.0.1", **kw) -> httpx.AsyncClient:
    return httpx.AsyncClient(base_url=url, timeout=120, transport=httpx.AsyncHTTPTransport(local_address=host), **kw)


async def timed(coro):
    t = time.perf_counter()
    r = await coro
    return r, time.perf_counter() - t


def statuses(rs) -> str:
    out: dict[int, int] = {}
    for r in rs:
        out[r.status_code] = out.get(r.status_code, 0) + 1
    return " ".join(f"{k}x{v}" for k, v in sorted(out.items()))


async def bench(url: str, plots: int, slow_bodies: int, body_timeout_s: float) -> list[tuple[str, str, str]]:
    rows = []
    async with client(url) as c:
        r, dt = await timed(c.post("/v1/plans", json=example(unit_m=10, pursuer={
            "x": 0, "y": 0, "theta": 0, "speed": 5, "min_turn_radius": 1e9})))
        rows.append(("POST min_turn_radius 1e9, unit_m 10", f"{r.status_code} {r.json()['error']}", f"{dt * 1e3:.0f} ms"))
        r, dt = await timed(c.post("/v1/plans", json=example(unit_m=1e300)))
        rows.append(("POST unit_m 1e300", f"{r.status_code} {r.json()['error']}", f"{dt * 1e3:.0f} ms"))
        r, dt = await timed(c.post("/v1/plans", content=json.dumps(example(name="\ud800")).encode(),
                                   headers={"Content-Type": "application/json"}))
        rows.append(("POST name \"\\ud800\"", f"{r.status_code} {r.json()['issues'][0]['loc']}", f"{dt * 1e3:.0f} ms"))

        pid = (await c.post("/v1/plans", json=huge_arcs())).json()["id"]
        for q in ("arc_mode=waypoints", "arc_mode=waypoints&profile=generic"):
            r, dt = await timed(c.get(f"/v1/plans/{pid}/mission?{q}"))
            rows.append((f"GET /mission?{q} (1,000 km arcs)", f"{r.status_code}, {len(r.content):,} B",
                         f"{dt * 1e3:.0f} ms"))
        pid = (await c.post("/v1/plans", json=example(origin={"lat": 80, "lon": 180}))).json()["id"]
        r, dt = await timed(c.get(f"/v1/plans/{pid}/plot.png?axes=lonlat"))
        rows.append(("GET plot.png?axes=lonlat at lat 80, lon 180", str(r.status_code), f"{dt * 1e3:.0f} ms"))

        pid = (await c.post("/v1/plans", json=example(name="n" * 200))).json()["id"]
        burst = [asyncio.create_task(c.get(f"/v1/plans/{pid}/plot.svg")) for _ in range(plots)]
        await asyncio.sleep(0.05)
        health = []
        while not all(t.done() for t in burst):
            health.append((await timed(c.get("/healthz")))[1])
        done = [t.result() for t in burst]
        rows.append((f"{plots} concurrent plot.svg", statuses(done), ""))
        rows.append(("  /healthz meanwhile", f"{len(health)} answered", f"max {max(health, default=0) * 1e3:.0f} ms"))

    async with client(url, "127.0.0.2") as hog, client(url, "127.0.0.3") as other:
        hogs = [asyncio.create_task(hog.post("/v1/plans", json=crowded(i))) for i in range(2)]
        await asyncio.sleep(0.2)
        others = []
        for i in range(10):
            others.append(await timed(other.post("/v1/plans", json=example("ex1b"))))
        hogged = await asyncio.gather(*hogs)
        rows.append(("2 POSTs of 64 airspaces, budget 10 s, one client", statuses(hogged), ""))
        rows.append(("  10 POSTs of another client meanwhile", statuses(r for r, _ in others),
                     f"max {max(dt for _, dt in others) * 1e3:.0f} ms"))

    host, port = url.removeprefix("http://").split(":")
    socks, t0 = [], time.perf_counter()
    for _ in range(slow_bodies):
        s = socket.create_connection((host, int(port)))
        s.sendall(b"POST /v1/plans HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                  b"Content-Length: 100000\r\n\r\n{")
        socks.append(s)
    async with client(url) as c:
        r, dt = await timed(c.get("/healthz"))
    rows.append((f"{slow_bodies} sockets stalled mid-body", f"/healthz {r.status_code}", f"{dt * 1e3:.0f} ms"))
    answered = 0
    for s in socks:
        s.settimeout(body_timeout_s + 30)
        try:
            answered += s.recv(64).startswith(b"HTTP/1.1 408")
        except OSError:
            pass
        s.close()
    rows.append(("  answered 408", f"{answered} of {slow_bodies}", f"all by {time.perf_counter() - t0:.1f} s"))
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--plots", type=int, default=70)
    p.add_argument("--slow-bodies", type=int, default=100)
    p.add_argument("--body-timeout", type=float, default=2.0)
    args = p.parse_args()
    with serve(1, "process", 2, GCS_BODY_TIMEOUT_S=str(args.body_timeout)) as url:
        rows = asyncio.run(bench(url, args.plots, args.slow_bodies, args.body_timeout))
    w = max(len(r[0]) for r in rows)
    v = max(len(r[1]) for r in rows)
    print(f"{'reproduction':<{w}}  {'answer':<{v}}  cost")
    for what, answer, cost in rows:
        print(f"{what:<{w}}  {answer:<{v}}  {cost}")


if __name__ == "__main__":
    main()
