"""Zone-file import cost: GeoJSON and ED-269 documents of N polygon zones (V vertices each) read into
scenario airspaces and validated with a scenario, as `gcs plan --zones` does before planning.

    python bench/zones_import.py                  # N = 50, 300, 1000, 2000; V = 24
    python bench/zones_import.py --vertices 200

Prints, per N: the file size of each format, the import time and the scenario validation time
(best of 3). Planning time for many zones is the planner's own benchmark.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from gcs.errors import ScenarioError
from gcs.zones import import_zones, with_zones

SCENARIO = json.loads((Path(__file__).resolve().parent.parent / "examples" / "zones" / "dhaka.json").read_text())


def ring(k: int, vertices: int) -> list[list[float]]:
    lat, lon = 23.70 + 0.004 * (k % 50), 90.30 + 0.004 * (k // 50)
    pts = [[lon + 0.001 * math.cos(2 * math.pi * i / vertices), lat + 0.001 * math.sin(2 * math.pi * i / vertices)]
           for i in range(vertices)]
    return pts + [pts[0]]


def geojson(n: int, vertices: int) -> dict:
    return {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": f"Z{k}", "upper_m": 120.0},
         "geometry": {"type": "Polygon", "coordinates": [ring(k, vertices)]}} for k in range(n)]}


def ed269(n: int, vertices: int) -> dict:
    return {"title": "bench", "features": [
        {"identifier": f"Z{k}", "name": "zone", "restriction": "PROHIBITED", "applicability": [{"permanent": "YES"}],
         "geometry": [{"uomDimensions": "M", "lowerLimit": 0, "lowerVerticalReference": "AGL", "upperLimit": 120,
                       "upperVerticalReference": "AGL",
                       "horizontalProjection": {"type": "Polygon", "coordinates": [ring(k, vertices)]}}]}
        for k in range(n)]}


def best(f, repeat: int = 3) -> tuple[float, object]:
    out, times = None, []
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--zones", type=int, nargs="+", default=[50, 300, 1000, 2000])
    ap.add_argument("--vertices", type=int, default=24)
    args = ap.parse_args()
    print(f"{'zones':>6} {'format':>8} {'bytes':>10} {'import s':>9} {'validate s':>11}")
    for n in args.zones:
        for name, make in (("geojson", geojson), ("ed269", ed269)):
            doc = make(n, args.vertices)
            size = len(json.dumps(doc))
            t_import, zones = best(lambda: import_zones(doc))
            try:
                t_valid, _ = best(lambda: with_zones(SCENARIO, zones))
                valid = f"{t_valid:11.3f}"
            except ScenarioError as err:  # past the scenario's airspace bound: said, not timed
                valid = f"  refused: {err.issues[0][1][:60]}"
            print(f"{n:>6} {name:>8} {size:>10,} {t_import:9.3f} {valid}")


if __name__ == "__main__":
    main()
