"""Live interception on the mock (sped up) or ArduPlane SITL: re-plans, observation-to-active latency and the miss.

    python bench/live.py [--speedup K] [--case turn|speed|both|straight ...] [--seeds 1,2,3] [--loop-only]
                         [--like-sitl | --sitl [--wind SPEED,FROM_DEG]]

Each case flies the loop, with its default policy, against the scripted target (1 Hz, 10 m
noise, 1 s latency, its noise drawn from each seed) and prints the re-plans with their
reasons, the latency from the observation that caused each plan to the mission being active
(vehicle seconds, and wall seconds), the closest approach to the true target and any airspace
entered; then (unless --loop-only) the same case planned once without the loop (the first plan
only) for comparison; last, a summary of the misses. The mock is the test suite's (R_min 100 m,
the kinder default airframe) or, with --like-sitl, the SITL flight's (R_min 150 m, the mock
calibrated as ArduPlane SITL: sitl_mock.SITL_CALIBRATION). With --sitl (ARDUPLANE set) the
cases fly on ArduPlane SITL at sea level (tests/sitl/live.py; R_min 150 m, default speed-up 5).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from live_cases import CASES, fly  # noqa: E402

MOCK_LIMIT_M, SITL_LIMIT_M = 25.0, 40.0  # the acceptance: the mock sped up, SITL at sea level


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--speedup", type=float, default=None, help="default 4 on the mock, 5 on SITL")
    p.add_argument("--case", action="append", choices=sorted(CASES), default=None)
    p.add_argument("--seeds", type=lambda t: [int(v) for v in t.split(",")], default=[7],
                   help="the target noise's seeds, one flight each (default 7)")
    p.add_argument("--loop-only", action="store_true", help="skip the planned-once comparison")
    p.add_argument("--like-sitl", action="store_true", help="the mock as the SITL flight: R_min 150 m, calibrated")
    p.add_argument("--sitl", action="store_true", help="fly on ArduPlane SITL (the ARDUPLANE binary)")
    p.add_argument("--wind", type=lambda t: tuple(float(v) for v in t.split(",")), default=(0.0, 0.0),
                   metavar="SPEED,FROM_DEG", help="SITL's wind (SIM_WIND_SPD, SIM_WIND_DIR)")
    args = p.parse_args()
    cases = args.case or ["turn", "speed", "both"]
    modes = (True,) if args.loop_only else (True, False)
    if args.sitl:
        return sitl(cases, args.seeds, modes, args.speedup or 5.0, args.wind)
    speedup = args.speedup or 4.0
    misses = []
    for seed in args.seeds:
        for name in cases:
            for loop in modes:
                t0 = time.monotonic()
                r = fly(CASES[name], speedup=speedup, replan=loop, seed=seed, like_sitl=args.like_sitl)
                wall = time.monotonic() - t0
                label = "loop" if loop else "once"
                print(f"{name:8s} seed {seed} {label}: outcome {r.outcome}, closest approach {r.closest_m:.1f} m at "
                      f"t={r.closest_t:.1f} s, fence breaches {r.breaches}, re-plans {r.replans}, "
                      f"observations {r.observations}, {wall:.1f} s wall")
                for u in r.uploads:
                    print(f"    plan {u['index']} at t={u['t']:.1f} s: {u['reason']}; latency {u['latency_s']:.2f} s "
                          f"vehicle time ({u['latency_s'] / speedup:.2f} s wall), assumed "
                          f"{u['assumed_latency_s']:.2f} s")
                if loop:
                    misses.append((name, seed, r.outcome, r.closest_m, r.breaches > 0))
    summary("mock" + (" like SITL" if args.like_sitl else ""), misses, MOCK_LIMIT_M)
    return 0


def summary(vehicle: str, misses: list, limit: float) -> None:
    if not misses:
        return
    over = [m for m in misses if m[2] != "intercept" or m[3] > limit or m[4]]
    print(f"{vehicle}, loop: {len(misses)} flights, closest approach {min(m[3] for m in misses):.1f}-"
          f"{max(m[3] for m in misses):.1f} m, {len(over)} over {limit:g} m, not intercepted or inside an airspace"
          + "".join(f"\n    {n} seed {s}: {o}, {c:.1f} m{', airspace entered' if b else ''}" for n, s, o, c, b in over))


def sitl(cases: list[str], seeds: list[int], modes: tuple, speedup: float, wind: tuple[float, float]) -> int:
    import tempfile

    from sitl.harness import FlightSetup
    from sitl.live import LIVE_CASES, fly_live
    from sitl.process import Sitl, binary_from_env, check_binary, free_instance

    binary = binary_from_env()
    if binary is None:
        print("ARDUPLANE is not set (the ArduPlane SITL binary)", file=sys.stderr)
        return 2
    check_binary(binary)
    misses = []
    for seed in seeds:
        for name in cases:
            for loop in modes:
                t0 = time.monotonic()
                with tempfile.TemporaryDirectory() as work, \
                        Sitl(binary, Path(work), instance=free_instance(), home=(47.0, 8.0, 0.0, 90.0),
                             speedup=speedup) as s:
                    f = fly_live(s, LIVE_CASES[name], replan=loop, seed=seed,
                                 setup=FlightSetup(wind_mps=wind[0], wind_from_deg=wind[1]))
                print(f"SITL {name:8s} seed {seed} {'loop' if loop else 'once'}: {f.line()}, closest at "
                      f"t={f.closest_t:.1f} s, {time.monotonic() - t0:.0f} s wall (speed-up {speedup:g})"
                      + (f", SITL wind {wind[0]:g} m/s from {wind[1]:g}°" if wind[0] else ""))
                for u in f.uploads:
                    print(f"    plan {u.index} at t={u.t:.1f} s: {u.reason}; latency {u.latency_s:.2f} s vehicle "
                          f"time ({u.latency_s / speedup:.2f} s wall), plan {u.plan_s:.2f} upload {u.upload_s:.2f} "
                          f"activate {u.activate_s:.2f}, intercept at t={u.intercept_t:.1f} s"
                          + (f", planned in wind {f.winds[u.index][0]:.1f} m/s from {f.winds[u.index][1]:.0f}°"
                             if u.index < len(f.winds) and f.winds[u.index] else ""))
                if loop:
                    misses.append((name, seed, f.outcome, f.closest_m, any(c <= 0 for c in f.clearance_m.values())))
    summary("ArduPlane SITL", misses, SITL_LIMIT_M)
    return 0


if __name__ == "__main__":
    sys.exit(main())
