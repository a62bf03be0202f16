"""How fast the mock vehicle simulates: simulated seconds per wall second while it flies
a loiter (flight model only) and while a client also receives its position stream.

    python bench/mock_speed.py [--seconds S]
"""
from __future__ import annotations

import argparse
import time

from sitl_mock import MockVehicle
from sitl_mock.testing import GroundClient


def rate(speedup: float, seconds: float, with_client: bool, step: float) -> tuple[float, int]:
    with MockVehicle("udpin:127.0.0.1:0", speedup=speedup, sim_step_s=step, max_wall_rate_hz=1000.0) as v:
        received = 0
        with GroundClient(v.port) as g:
            if with_client:
                g.hello()
            v.autopilot.arm(True)
            v.autopilot.set_mode(12)  # LOITER: the flight model runs every step
            t0, s0 = time.monotonic(), v.sim_time
            while time.monotonic() - t0 < seconds:
                if with_client:
                    g.poll()
                    received += len(g.drain(("GLOBAL_POSITION_INT",)))
                else:
                    time.sleep(0.05)
            return (v.sim_time - s0) / (time.monotonic() - t0), received


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    args = ap.parse_args()
    print("speed-up asked | step | client | simulated s per wall s | positions received per wall s")
    for speedup in (100.0, 1000.0, 5000.0):
        for step in (0.02,):
            for client in (False, True):
                r, n = rate(speedup, args.seconds, client, step)
                print(f"{speedup:14.0f} | {step:4.2f} | {'yes' if client else 'no':6s} | {r:22.0f} | "
                      f"{n / args.seconds:8.0f}")


if __name__ == "__main__":
    main()
