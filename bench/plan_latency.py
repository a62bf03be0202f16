"""Planning latency: per-case medians of the whole plan_scenario() call and its NLP share,
delayed plans against undelayed plans of the same size, the time-weighted search in wind
against still air, and how avoid mode scales with the number of airspaces.

    python bench/plan_latency.py [--repeat N] [--wind-only] [--delayed-only]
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


def delayed_table(repeat: int) -> None:
    """Each delayed plan beside the undelayed plan of the same size, planned in turn
    (medians of `repeat` runs, wall clock and CPU time)."""
    print(f"{'delayed':12} {'route':16} {'median ms':>10} {'undelayed ms':>13} {'ratio':>6} {'CPU ratio':>10} "
          f"{'NLP iter':>9}   (planned in turn, medians of {repeat}; NLP iterations delayed/undelayed)")
    for name, slow, plain in delayed_pairs():
        scns = [parse_scenario(slow), parse_scenario(plain)]
        plan, other = plan_scenario(scns[0]), plan_scenario(scns[1])
        assert plan.delay is not None and other.delay is None, name
        t_d, t_u = interleaved(scns, repeat, mode=None)
        c_d, c_u = interleaved(scns, repeat, mode=None, clock=time.process_time)
        its = f"{plan.solver.nlp.iterations}/{other.solver.nlp.iterations}"
        print(f"{name:12} {plan.route:16} {t_d * 1e3:10.2f} {t_u * 1e3:13.2f} {t_d / t_u:6.2f} {c_d / c_u:10.2f} "
              f"{its:>9}")
        if name == "loops":
            delay_search_parts(slow, repeat)


def delay_search_parts(data: dict, repeat: int) -> None:
    """Where a delayed plan's CPU time goes: the graphs built from poses on the start turn
    and their lengths_to calls, against the whole plan (the graph methods timed in place)."""
    from gcs.planning.graph import Graph
    scn = parse_scenario(data)
    plan_scenario(scn)  # warm
    spent = {"graphs": 0.0, "lengths": 0.0, "n": 0}
    build, measure = Graph.__init__, Graph.lengths_to

    def built(self, *args, **kwargs):
        t0 = time.process_time()
        build(self, *args, **kwargs)
        if kwargs.get("base") is not None:
            spent["graphs"] += time.process_time() - t0
            spent["n"] += 1

    def measured(self, *args, **kwargs):
        t0 = time.process_time()
        out = measure(self, *args, **kwargs)
        if self._lent is not None:  # a graph from a moved start
            spent["lengths"] += time.process_time() - t0
        return out

    Graph.__init__, Graph.lengths_to = built, measured
    try:
        t0 = time.process_time()
        for _ in range(repeat):
            plan_scenario(scn)
        whole = (time.process_time() - t0) / repeat
    finally:
        Graph.__init__, Graph.lengths_to = build, measure
    n = spent["n"] / repeat
    print(f"  CPU per plan {whole * 1e3:.1f} ms (timed in place, means of {repeat}): {n:.0f} graphs from start-turn "
          f"poses {spent['graphs'] / repeat * 1e3:.1f} ms, their lengths_to {spent['lengths'] / repeat * 1e3:.1f} ms")


def windy(data: dict, ratio: float, from_deg: float) -> dict:
    """The scenario in a wind of `ratio` times the pursuer's airspeed, blowing from `from_deg`
    (compass for wgs84, the same angle as a maths angle for local scenarios)."""
    p = data["pursuer"]
    if data.get("frame") == "local":
        return {**data, "wind": {"speed": ratio * p["speed"], "from_theta": math.radians(from_deg)}}
    return {**data, "wind": {"speed_mps": ratio * p["speed_mps"], "from_deg": from_deg}}


def wind_cases():
    for path in sorted(EXAMPLES.glob("*.json")):
        yield path.stem, json.loads(path.read_text())
    for name, slow, _ in delayed_pairs():
        yield "delayed " + name, slow


def interleaved(scenarios, repeat: int, mode: str | None = "avoid", clock=time.perf_counter) -> list[float]:
    """Median times of plans made in turn, so a change in the machine's load hits each alike
    (`clock` time.process_time for CPU time; mode None plans in the scenario's own mode)."""
    for scn in scenarios:
        plan_scenario(scn, mode=mode)  # warm
    times = [[] for _ in scenarios]
    for _ in range(repeat):
        for scn, ts in zip(scenarios, times):
            t0 = clock()
            plan_scenario(scn, mode=mode)
            ts.append(clock() - t0)
    return [statistics.median(ts) for ts in times]


def wind_table(repeat: int) -> None:
    print("wind (avoid mode): still air and the time-weighted search on the same paths (W = 1e-9 Va), "
          "timed in turn; W = 0.2 Va, median of 4 directions")
    print(f"{'case':20} {'still ms':>9} {'timed ms':>9} {'ratio':>6} {'0.2 Va ms':>10} {'ratio':>6}")
    for name, data in wind_cases():
        t0, t1 = interleaved([parse_scenario(data), parse_scenario(windy(data, 1e-9, 0.0))], repeat)
        ts = []
        for from_deg in (0, 90, 180, 270):
            try:
                ts.append(timed(parse_scenario(windy(data, 0.2, from_deg)), "avoid", max(3, repeat // 4))[0])
            except GcsError as err:
                print(f"{name:20} from {from_deg}: {err.code}: {err.reason}")
        t2 = statistics.median(ts) if ts else math.nan
        print(f"{name:20} {t0 * 1e3:9.2f} {t1 * 1e3:9.2f} {t1 / t0:6.2f} {t2 * 1e3:10.2f} {t2 / t0:6.2f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--wind-only", action="store_true", help="only the wind comparison")
    ap.add_argument("--delayed-only", action="store_true", help="only the delayed against undelayed plans")
    args = ap.parse_args()
    if args.wind_only:
        return wind_table(args.repeat)
    if args.delayed_only:
        return delayed_table(max(20, args.repeat))
    print(f"{'case':12} {'mode':6} {'route':16} {'median ms':>10} {'NLP ms':>8} {'NLP %':>6}")
    for path in sorted(EXAMPLES.glob("*.json")):
        scn = load_scenario(path)
        for mode in ("tour", "avoid"):
            t, n, plan = timed(scn, mode, args.repeat)
            print(f"{path.stem:12} {mode:6} {plan.route:16} {t * 1e3:10.2f} {n * 1e3:8.2f} {100 * n / t:6.1f}")
    print()
    delayed_table(max(20, args.repeat))
    print()
    wind_table(args.repeat)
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
