"""Planning latency: per-case medians of the whole plan_scenario() call and its NLP share,
delayed plans against undelayed plans of the same size, and how avoid mode scales with the
number of airspaces.

    python bench/plan_latency.py [--repeat N]
"""
from __future__ import annotations

import argparse
import json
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


DATA = Path(__file__).resolve().parent.parent / "tests" / "data"
DELAYED = json.loads((DATA / "delayed-sweep.json").read_text())


def delayed_pairs():
    """(name, delayed scenario, undelayed scenario of the same size): the target starts inside
    an airspace and leaves it, or starts outside where it would have left it, heading on."""
    base = {**DELAYED, "time_budget_s": 60}
    t = base["target"]
    outside = {**t, "y": t["y"] + 600.0}
    yield "local", base, {**base, "target": outside}
    from gcs.frame import GEOD
    lon, lat, _ = GEOD.fwd(8.0, 47.0, 90.0, 2500.0)
    lon2, lat2, _ = GEOD.fwd(lon, lat, 0.0, 600.0)
    geo = {"pursuer": {"lat": 47.0, "lon": 8.0, "heading_deg": 90, "speed_mps": 22, "min_turn_radius_m": 150},
           "target": {"lat": lat, "lon": lon, "heading_deg": 0, "speed_mps": 4},
           "airspaces": [{"lat": lat, "lon": lon, "radius_m": 500}], "safety_margin_m": 10, "time_budget_s": 60}
    yield "wgs84", geo, {**geo, "target": {**geo["target"], "lat": lat2, "lon": lon2}}
    three = {**base, "airspaces": base["airspaces"] + [{"x": 1200, "y": 700, "radius": 250},
                                                       {"x": 1300, "y": -800, "radius": 300}]}
    yield "local, 3 air", three, {**three, "target": outside}
    # no start-turn hold flies exactly on time: the delay is flown as loops on a straight;
    # 8 units along its course the target is outside (its track passes 1.9 from the centre)
    looped = json.loads((DATA / "delayed-loops.json").read_text())
    t = looped["target"]
    moved = {**t, "x": t["x"] + 8 * math.cos(t["theta"]), "y": t["y"] + 8 * math.sin(t["theta"])}
    yield "loops", looped, {**looped, "target": moved}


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
    print(f"{'delayed':12} {'route':16} {'median ms':>10} {'undelayed ms':>13} {'ratio':>6}")
    for name, slow, plain in delayed_pairs():
        t_d, _, plan = timed(parse_scenario(slow), None, args.repeat)
        t_u, _, _ = timed(parse_scenario(plain), None, args.repeat)
        assert plan.delay is not None, name
        print(f"{name:12} {plan.route:16} {t_d * 1e3:10.2f} {t_u * 1e3:13.2f} {t_d / t_u:6.2f}")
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
