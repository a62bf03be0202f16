"""Live interception on the mock (sped up): re-plans, observation-to-active latency and the miss.

    python bench/live.py [--speedup K] [--case turn|speed|both|straight ...]

Each case flies the loop against the mock's scripted ADS-B target (1 Hz, 10 m noise,
1 s latency) and prints the re-plans with their reasons, the latency from the observation
that caused each plan to the mission being active (vehicle seconds, and wall seconds),
the closest approach to the true target and any fence breach; then the same case planned
once without the loop (the first plan only) for comparison.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from live_cases import CASES, fly  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--speedup", type=float, default=4.0)
    p.add_argument("--case", action="append", choices=sorted(CASES), default=None)
    args = p.parse_args()
    for name in args.case or ["turn", "speed", "both"]:
        for loop in (True, False):
            t0 = time.monotonic()
            r = fly(CASES[name], speedup=args.speedup, replan=loop)
            wall = time.monotonic() - t0
            label = "loop" if loop else "once"
            print(f"{name:8s} {label}: outcome {r.outcome}, closest approach {r.closest_m:.1f} m at "
                  f"t={r.closest_t:.1f} s, fence breaches {r.breaches}, re-plans {r.replans}, "
                  f"observations {r.observations}, {wall:.1f} s wall")
            for u in r.uploads:
                print(f"    plan {u['index']} at t={u['t']:.1f} s: {u['reason']}; latency {u['latency_s']:.2f} s "
                      f"vehicle time ({u['latency_s'] / args.speedup:.2f} s wall), assumed "
                      f"{u['assumed_latency_s']:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
