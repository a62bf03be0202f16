"""Planning latency: per-case medians of the whole plan_scenario() call and its NLP share,
and how avoid mode scales with the number of airspaces.

    python bench/plan_latency.py [--repeat N]
"""
from __future__ import annotations

import argparse
import math
import random
import statistics
import time
from pathlib import Path

from gcs.errors import GcsError
from gcs.planning.planner import plan_scenario
from gcs.scenario import load_scenario, parse_scenario

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def timed(scn, mode, repeat):
    plan_scenario(scn, mode=mode)  # warm: builds the NLP for this shape once
    total, nlp = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        plan = plan_scenario(scn, mode=mode)
        total.append(time.perf_counter() - t0)
        nlp.append(plan.solver.nlp.solve_s or 0.0)
    return statistics.median(total), statistics.median(nlp), plan


def scaling_scenario(n: int, seed: int) -> dict:
    """n airspaces scattered between the pursuer and a crossing target."""
    rng = random.Random(seed)
    air = []
    while len(air) < n:
        x, y, r = rng.uniform(5, 95), rng.uniform(-30, 30), rng.uniform(2, 6)
        if math.hypot(x, y) > r + 3 and all(math.hypot(x - a["x"], y - a["y"]) > r + a["radius"] + 1 for a in air):
            air.append({"x": x, "y": y, "radius": r})
    return {"frame": "local", "mode": "avoid",
            "pursuer": {"x": 0, "y": 0, "theta": 0.3, "speed": 7, "min_turn_radius": 1},
            "target": {"x": 110, "y": 40, "theta": -2.0, "speed": 2}, "airspaces": air}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=50)
    args = ap.parse_args()
    print(f"{'case':12} {'mode':6} {'route':16} {'median ms':>10} {'NLP ms':>8} {'NLP %':>6}")
    for path in sorted(EXAMPLES.glob("*.json")):
        scn = load_scenario(path)
        for mode in ("tour", "avoid"):
            t, n, plan = timed(scn, mode, args.repeat)
            print(f"{path.stem:12} {mode:6} {plan.route:16} {t * 1e3:10.2f} {n * 1e3:8.2f} {100 * n / t:6.1f}")
    print()
    print(f"{'airspaces':>9} {'wrapped':>8} {'median ms':>10} {'NLP ms':>8}   (avoid mode, 5 seeds each)")
    for n in range(0, 13):
        ts, ns, wrapped = [], [], []
        for seed in range(5):
            scn = parse_scenario(scaling_scenario(n, seed))
            try:
                t, nl, plan = timed(scn, "avoid", max(3, args.repeat // 10))
            except GcsError as err:
                print(f"{n:9d} seed {seed}: {err.code}: {err.reason}")
                continue
            ts.append(t), ns.append(nl), wrapped.append(plan.route.count("+") - 1)
        print(f"{n:9d} {statistics.mean(wrapped):8.1f} {statistics.median(ts) * 1e3:10.2f} {statistics.median(ns) * 1e3:8.2f}")


if __name__ == "__main__":
    main()
