"""Planning time against the number of zones: polygon zones by the hundred, and the
circle airspaces of earlier releases for comparison.

A city-like field (local frame, metres): zones 80 to 400 m across (triangles to
octagons, a quarter of them concave), scattered without overlap over a square of side
max(7 km, sqrt(n / 3) km) (from 150 zones on, the density of a city: 3 zones per km^2);
the pursuer (20 m/s, R_min 60 m, margin 10 m) starts at one edge and the target
(5 m/s) crosses the field 4 to 6 km ahead. Medians of whole plan_scenario() calls, wall
clock and the process's CPU time (the machine is shared: CPU time is the steadier figure).

    python bench/zones_scale.py [--repeat N] [--counts 50,100,...] [--seeds K] [--reach-km 4,6] [--circles]
                                [--save FILE | --compare FILE]

--save writes every plan's intercept, segments, delay and exit to FILE (JSON); --compare
plans the same fields again and reports any number that differs by more than 1e-12
(relative) from FILE's: a change meant to make planning faster must leave them equal.
"""
from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import time

from gcs.errors import GcsError
from gcs.planning.planner import plan_scenario
from gcs.scenario import parse_scenario

DENSITY_PER_KM2 = 3.0


def _polygon(rng: random.Random, x: float, y: float, r: float) -> list[dict]:
    n = rng.randint(3, 8)
    a0 = rng.uniform(0, 2 * math.pi)  # star-shaped about (x, y), no angular gap near pi: simple
    angles = [a0 + 2 * math.pi * (k + rng.uniform(-0.3, 0.3)) / n for k in range(n)]
    concave = n >= 5 and rng.random() < 0.25
    pts = []
    for k, a in enumerate(angles):
        rr = r * (0.45 if concave and k % 2 else rng.uniform(0.8, 1.0))
        pts.append({"x": x + rr * math.cos(a), "y": y + rr * math.sin(a)})
    return pts


def field(n: int, seed: int, polygons: bool = True, reach_m: tuple[float, float] = (4000, 6000)) -> dict:
    """n zones (polygons, or circles of the same sizes) around a pursuer and a target
    `reach_m` ahead."""
    rng = random.Random(seed)
    side = 1000.0 * math.sqrt(max(n, 1) / DENSITY_PER_KM2)
    side = max(side, 7000.0)
    pursuer = (0.0, 0.0)
    target = (rng.uniform(*reach_m), rng.uniform(-1500, 1500) * reach_m[0] / 4000)
    zones, placed = [], []
    while len(zones) < n:
        x, y = rng.uniform(-0.3 * side, 0.7 * side), rng.uniform(-0.5 * side, 0.5 * side)
        r = rng.uniform(40, 200)
        if math.hypot(x - pursuer[0], y - pursuer[1]) < r + 300 or math.hypot(x - target[0], y - target[1]) < r + 100:
            continue
        if any(math.hypot(x - px, y - py) < r + pr + 30 for px, py, pr in placed):
            continue
        placed.append((x, y, r))
        name = f"zone-{len(zones) + 1}"
        zones.append({"name": name, "polygon": _polygon(rng, x, y, r)} if polygons else
                     {"name": name, "x": x, "y": y, "radius": r})
    return {"frame": "local", "time_budget_s": 60, "safety_margin": 10.0,
            "pursuer": {"x": pursuer[0], "y": pursuer[1], "theta": 0.0, "speed": 20, "min_turn_radius": 60},
            "target": {"x": target[0], "y": target[1], "theta": rng.uniform(0, 2 * math.pi), "speed": 5},
            "airspaces": zones}


def timed(scn, repeat: int) -> tuple[float, float, object]:
    plan = plan_scenario(scn)  # warm: the NLP for this shape is built once
    ts, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        plan = plan_scenario(scn)
        ts.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(ts), statistics.median(cpu), plan


def fingerprint(plan) -> dict:
    d = plan.model_dump(mode="json")
    return {k: d.get(k) for k in ("intercept", "segments", "delay", "exit")}


def differences(a, b, path: str = "") -> list[str]:
    """Where two fingerprints differ: numbers by more than 1e-12 (relative), anything else at all."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{path}: fields {sorted(a.keys() ^ b.keys())}"]
        return [m for k in a for m in differences(a[k], b[k], f"{path}.{k}")]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} items, not {len(b)}"]
        return [m for i, (u, v) in enumerate(zip(a, b)) for m in differences(u, v, f"{path}[{i}]")]
    if isinstance(a, float) and isinstance(b, float):
        return [] if abs(a - b) <= 1e-12 * max(1.0, abs(a)) else [f"{path}: {a!r}, not {b!r}"]
    return [] if a == b else [f"{path}: {a!r}, not {b!r}"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--counts", default="10,50,100,200,300,500,1000")
    ap.add_argument("--circles", action="store_true", help="circle airspaces of the same sizes instead")
    ap.add_argument("--reach-km", default="4,6", help="how far ahead the target starts, km (from,to)")
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--save", metavar="FILE", help="write the plans' fingerprints to FILE")
    group.add_argument("--compare", metavar="FILE", help="compare the plans with FILE's fingerprints")
    args = ap.parse_args()
    kind = "circles" if args.circles else "polygons"
    saved = json.loads(open(args.compare).read()) if args.compare else {}
    prints, differ = {}, 0
    print(f"{'zones':>6} {'kind':8} {'in reach':>8} {'wrapped':>8} {'median s':>9} {'worst s':>8} {'CPU s':>6}"
          f" {'worst':>6}   ({args.seeds} seeds)")
    for n in (int(c) for c in args.counts.split(",")):
        ts, cpus, wrapped, in_reach = [], [], [], []
        for seed in range(args.seeds):
            reach = tuple(1000 * float(v) for v in args.reach_km.split(","))
            scn = parse_scenario(field(n, seed, not args.circles, reach))
            try:
                t, cpu, plan = timed(scn, args.repeat)
            except GcsError as err:
                print(f"{n:6d} seed {seed}: {err.code}: {err.reason}")
                continue
            assert plan.verification.ok
            key = f"{kind}/{n}/{seed}/{args.reach_km}"
            prints[key] = fingerprint(plan)
            if key in saved and (found := differences(prints[key], saved[key])):
                differ += 1
                print(f"{n:6d} seed {seed}: the plan differs from {args.compare}: " + "; ".join(found[:3]))
            ts.append(t)
            cpus.append(cpu)
            wrapped.append(sum(1 for s in plan.segments if s.type == "arc" and s.role == "airspace"))
            note = next((n for n in plan.solver.search.notes if n.startswith("planned around the")), None)
            in_reach.append(int(note.split()[3]) if note else len(plan.airspaces))
        if ts:
            print(f"{n:6d} {kind:8} {statistics.mean(in_reach):8.1f} {statistics.mean(wrapped):8.1f} {statistics.median(ts):9.3f} "
                  f"{max(ts):8.3f} {statistics.median(cpus):6.2f} {max(cpus):6.2f}")
    if args.save:
        with open(args.save, "w") as f:
            json.dump(prints, f)
    if args.compare:
        print(f"{differ} of {len(prints)} plans differ from {args.compare}"
              f" ({len(set(prints) - set(saved))} not in it)")
        raise SystemExit(1 if differ else 0)


if __name__ == "__main__":
    main()
