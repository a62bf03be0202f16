"""Load test: sustained plans per second and latency of POST /v1/plans on a real server.

Starts `gcs serve` on 127.0.0.1 (a free port, a temporary data dir) unless --url is
given, then keeps --concurrency requests in flight over the paper cases
(examples/ex*.json) until --requests are done or --max-seconds pass, and prints a
table per case. Target on a 2-core machine: >= 50 plans/s with p99 <= 200 ms.

    python bench/load.py                         # default: 1 uvicorn worker, process pool
    python bench/load.py --workers 2             # two uvicorn worker processes
    python bench/load.py --executor thread       # plan on threads (serialised)
    python bench/load.py --rate 50               # open loop at 50 plans/s
    python bench/load.py --url http://127.0.0.1:8000 --requests 2000
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from contextlib import contextmanager
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent


@contextmanager
def serve(workers: int, executor: str, plan_workers: int | None, **extra_env: str):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "GCS_PLAN_EXECUTOR": executor, **extra_env}
    if plan_workers:
        env["GCS_PLAN_WORKERS"] = str(plan_workers)
    with tempfile.TemporaryDirectory() as data:
        proc = subprocess.Popen([sys.executable, "-m", "gcs.cli", "serve", "--port", "0", "--data-dir", data,
                                 "--workers", str(workers)], cwd=ROOT, env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        try:
            line = proc.stdout.readline()  # "listening on http://127.0.0.1:PORT", or "" if it died
            if not line.startswith("listening on "):
                raise SystemExit("server did not start")
            url = line.split()[-1]
            deadline = time.monotonic() + 60
            while True:
                try:
                    if httpx.get(f"{url}/healthz", timeout=1).status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise SystemExit("server did not start")
                time.sleep(0.1)
            yield url
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()


def percentile(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q / 100 * (len(s) - 1))))]


async def run(url: str, cases: dict[str, dict], n: int, concurrency: int, max_s: float, warmup: int,
              rate: float | None = None):
    names = sorted(cases)
    lat: dict[str, list[float]] = defaultdict(list)
    errors: dict[str, int] = defaultdict(int)
    async with httpx.AsyncClient(base_url=url, timeout=30,
                                 limits=httpx.Limits(max_connections=concurrency)) as client:
        for i in range(warmup):  # first plans in each worker import and compile
            await client.post("/v1/plans", json=cases[names[i % len(names)]])
        counter = iter(range(n))
        t0 = time.perf_counter()
        deadline = t0 + max_s

        async def worker():
            for i in counter:
                if time.perf_counter() > deadline:
                    return
                name = names[i % len(names)]
                s = time.perf_counter()
                r = await client.post("/v1/plans", json=cases[name])
                if r.status_code == 201:
                    lat[name].append(time.perf_counter() - s)
                else:
                    errors[name] += 1

        async def one(i: int):
            # Open loop: request i leaves at t0 + i/rate whether or not earlier ones are done,
            # so latency includes queueing at the offered rate.
            await asyncio.sleep(max(0.0, t0 + i / rate - time.perf_counter()))
            name = names[i % len(names)]
            s = time.perf_counter()
            r = await client.post("/v1/plans", json=cases[name])
            (lat[name].append(time.perf_counter() - s) if r.status_code == 201
             else errors.__setitem__(name, errors[name] + 1))

        if rate:
            await asyncio.gather(*(one(i) for i in range(min(n, int(rate * max_s)))))
        else:
            await asyncio.gather(*(worker() for _ in range(concurrency)))
        wall = time.perf_counter() - t0
    return lat, errors, wall


def table(lat, errors, wall) -> str:
    rows = [f"{'case':<10} {'n':>5} {'err':>4} {'p50 ms':>8} {'p99 ms':>8} {'max ms':>8}"]
    everything: list[float] = []
    for name in sorted(set(lat) | set(errors)):
        v = lat.get(name, [])
        everything += v
        if v:
            rows.append(f"{name:<10} {len(v):>5} {errors.get(name, 0):>4} {percentile(v, 50) * 1e3:>8.1f} "
                        f"{percentile(v, 99) * 1e3:>8.1f} {max(v) * 1e3:>8.1f}")
    n_err = sum(errors.values())
    if everything:
        rows.append(f"{'all':<10} {len(everything):>5} {n_err:>4} {percentile(everything, 50) * 1e3:>8.1f} "
                    f"{percentile(everything, 99) * 1e3:>8.1f} {max(everything) * 1e3:>8.1f}")
        rows.append(f"sustained: {len(everything) / wall:.1f} plans/s over {wall:.1f} s "
                    f"(mean {statistics.mean(everything) * 1e3:.1f} ms)")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--url", help="use this running server instead of starting one")
    p.add_argument("--requests", type=int, default=1000)
    p.add_argument("--concurrency", type=int, default=8, help="closed loop: requests in flight")
    p.add_argument("--rate", type=float, default=None, help="open loop: offered plans per second instead")
    p.add_argument("--max-seconds", type=float, default=60.0)
    p.add_argument("--warmup", type=int, default=16)
    p.add_argument("--workers", type=int, default=1, help="uvicorn worker processes")
    p.add_argument("--executor", choices=("process", "thread"), default="process")
    p.add_argument("--plan-workers", type=int, default=None, help="planning processes/threads per worker")
    args = p.parse_args(argv)
    cases = {f.stem: json.loads(f.read_text()) for f in sorted((ROOT / "examples").glob("ex*.json"))}

    def go(url: str) -> None:
        lat, errors, wall = asyncio.run(run(url, cases, args.requests, args.concurrency, args.max_seconds,
                                            args.warmup, args.rate))
        load = f"offered {args.rate:g}/s" if args.rate else f"concurrency {args.concurrency}"
        print(f"POST /v1/plans x{sum(map(len, lat.values()))}, {load}, "
              f"{args.workers} uvicorn worker(s), {args.executor} planning")
        print(table(lat, errors, wall))

    if args.url:
        go(args.url)
    else:
        # All the load comes from one address: lift the per-client in-flight cap (docs/api.md "Bounds").
        with serve(args.workers, args.executor, args.plan_workers,
                   GCS_CLIENT_PLANS="1000", GCS_MAX_PLANS_QUEUED="1024") as url:
            go(url)
    return 0


if __name__ == "__main__":
    sys.exit(main())
