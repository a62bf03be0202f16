"""Time and cost of the fence polygon that replaces a zone too big for the vehicle's fence
(gcs/mavlink/enclose.py): rough rings of 90 to 1,000 vertices squeezed into 83, 20 and 8.

Each ring is a circle of the given radius whose vertices are moved out radially at random by up
to `rough` metres (seed 1). Medians of `--repeat` calls of `enclose`.

    python bench/fence_enclose.py [--repeat N]
"""
from __future__ import annotations

import argparse
import math
import random
import statistics
import time

from gcs.frame import Frame
from gcs.mavlink.enclose import enclose

CASES = [  # vertices, radius (m), rough (m), allowed vertices
    (90, 11000.0, 0.0, 82), (500, 2200.0, 33.0, 83), (500, 2200.0, 33.0, 20),
    (1000, 5500.0, 110.0, 83), (1000, 5500.0, 110.0, 8),
]


def ring(n: int, radius: float, rough: float, seed: int = 1) -> list[tuple[float, float]]:
    rng = random.Random(seed)
    frame = Frame.local(22.0, 88.0, 0.0, 1.0)
    radii = [radius + rough * rng.random() for _ in range(n)]  # star-shaped about the centre: simple
    pts = [(r * math.cos(2 * math.pi * k / n), r * math.sin(2 * math.pi * k / n)) for k, r in enumerate(radii)]
    lat, lon = frame.inverse([p[0] for p in pts], [p[1] for p in pts])
    return [(float(a), float(b)) for a, b in zip(lat, lon)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"{'vertices':>8} {'rough m':>7} {'into':>4} {'ms':>6}  result")
    for n, radius, rough, cap in CASES:
        zone = ring(n, radius, rough)
        times, got = [], None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            got = enclose(zone, cap)
            times.append(time.perf_counter() - t0)
        print(f"{n:>8} {rough:>7.0f} {cap:>4} {1000 * statistics.median(times):>6.0f}  {got.describe()}")


if __name__ == "__main__":
    main()
