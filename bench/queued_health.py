"""Health check latency while slow plans are queued, and how those plans end.

Starts `gcs serve` on 127.0.0.1 (bench/load.py's server), posts --plans scenarios of 64
small airspaces at once (ex2d crowded; each takes seconds on the two planning
processes) and, 50 ms later, GET /healthz; prints the health check's latency and each
plan's status and latency. tests/test_api_e2e.py checks only what does not depend on the
machine's load (the health check is answered first; every plan ends in a documented
status); the figures are here.

    python bench/queued_health.py
    python bench/queued_health.py --plans 12
"""
from __future__ import annotations

import argparse
import asyncio
import json
import random
import sys
import time

import httpx
from load import ROOT, serve


def crowded(seed: int) -> dict:
    rng = random.Random(seed)
    sc = json.loads((ROOT / "examples" / "ex2d.json").read_text())
    air: list[dict] = []
    while len(air) < 64:
        x, y = rng.uniform(-30, 60), rng.uniform(-30, 60)
        if x * x + y * y > 36 and all((x - a["x"]) ** 2 + (y - a["y"]) ** 2 > 16 for a in air):
            air.append({"x": x, "y": y, "radius": 1.0})
    return {**sc, "airspaces": air, "mode": "avoid"}


async def run(url: str, n: int) -> list[tuple[str, int, float]]:
    out: list[tuple[str, int, float]] = []
    async with httpx.AsyncClient(base_url=url, timeout=120) as client:
        t0 = time.perf_counter()

        async def plan(i: int):
            r = await client.post("/v1/plans", json=crowded(i))
            out.append((f"plan {i} {r.json().get('error', '')}".strip(), r.status_code, time.perf_counter() - t0))

        async def health():
            await asyncio.sleep(0.05)
            s = time.perf_counter()
            r = await client.get("/healthz")
            out.append(("healthz", r.status_code, time.perf_counter() - s))

        await asyncio.gather(*(plan(i) for i in range(n)), health())
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--plans", type=int, default=6)
    args = p.parse_args(argv)
    with serve(1, "process", None) as url:
        rows = asyncio.run(run(url, args.plans))
    for what, status, s in rows:
        print(f"{what:<24} {status}  {s * 1e3:8.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
