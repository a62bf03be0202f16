"""Longer fuzzing of a real `gcs serve` over HTTP from its OpenAPI document (schemathesis).

The test suite's version (tests/test_api_fuzz.py) runs in-process with about 1,300
requests; this one starts the server on 127.0.0.1 (or uses --url) and sends as many as
asked, positive and negative, then prints the statuses per operation. Exit 1 on any 5xx.

    python bench/fuzz.py --examples 300 --plan-examples 3000
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import httpx
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))
from load import ROOT, serve  # noqa: E402  (same directory)

NO_INPUT = {"GET /healthz"}  # nothing to violate: negative generation is unsatisfiable
TRANSPORT_KEYS = ("method", "url", "params", "json", "headers", "content", "data")


def fuzz(url: str, per_op: int, plan_posts: int) -> tuple[Counter, list[str]]:
    import schemathesis
    from schemathesis import GenerationMode

    client = httpx.Client(timeout=60)
    ids = [client.post(f"{url}/v1/plans", json=json.loads((ROOT / "examples" / f"{n}.json").read_text())).json()["id"]
           for n in ("ex1a", "ex2d", "bangladesh")]
    schema = schemathesis.openapi.from_dict(client.get(f"{url}/openapi.json").json())
    seen: Counter = Counter()
    failures: list[str] = []
    for result in schema.get_all_operations():
        op = result.ok()
        label = f"{op.method.upper()} {op.path}"
        modes = (GenerationMode.POSITIVE,) if label in NO_INPUT else (GenerationMode.POSITIVE, GenerationMode.NEGATIVE)
        for mode in modes:
            strategy = op.as_strategy(generation_mode=mode)
            if "{plan_id}" in op.path:
                strategy = st.one_of(strategy, *[op.as_strategy(generation_mode=mode, path_parameters={"plan_id": i})
                                                 for i in ids])

            @settings(max_examples=plan_posts if label == "POST /v1/plans" else per_op, deadline=None,
                      database=None, suppress_health_check=list(HealthCheck))
            @given(case=strategy)
            def run(case):
                kwargs = case.as_transport_kwargs(base_url=url)
                r = client.request(**{k: v for k, v in kwargs.items() if k in TRANSPORT_KEYS})
                seen[(label, r.status_code)] += 1
                if r.status_code >= 500:
                    failures.append(f"{label} {r.status_code}: {r.text[:200]} <- {json.dumps(kwargs, default=str)[:400]}")

            run()
    return seen, failures


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--url", help="fuzz this running server instead of starting one")
    p.add_argument("--examples", type=int, default=200, help="per operation and generation mode")
    p.add_argument("--plan-examples", type=int, default=2000, help="for POST /v1/plans")
    args = p.parse_args(argv)
    if args.url:
        seen, failures = fuzz(args.url, args.examples, args.plan_examples)
    else:
        with serve(1, "process", None) as url:
            seen, failures = fuzz(url, args.examples, args.plan_examples)
    for (label, status), n in sorted(seen.items()):
        print(f"{label:<42} {status:>4} {n:>6}")
    print(f"{sum(seen.values())} requests, {len(failures)} with a 5xx")
    for f in failures[:10]:
        print("  " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
