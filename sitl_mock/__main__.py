"""python -m sitl_mock --listen udpin:127.0.0.1:14550 [--out udpout:HOST:PORT ...] [options]: run the mock vehicle."""
from __future__ import annotations

import argparse
import sys

from .storage import PROFILES
from .vehicle import MockVehicle


def _home(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"--home {text!r}: expected LAT,LON,ALT")
    try:
        return tuple(float(p) for p in parts)  # type: ignore[return-value]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--home {text!r}: LAT, LON and ALT must be numbers") from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sitl_mock", description=__doc__.splitlines()[0])
    p.add_argument("--listen", default="udpin:127.0.0.1:14550", help="udpin:HOST:PORT (port 0 = any free port)")
    p.add_argument("--out", action="append", default=[], metavar="udpout:HOST:PORT",
                   help="also send heartbeats and telemetry to this ground station unasked, as SITL's --out "
                        "(repeatable; e.g. udpout:127.0.0.1:14550 for QGroundControl, MAVSDK or MAVProxy listening)")
    p.add_argument("--home", type=_home, default=(-35.363262, 149.165237, 584.0), metavar="LAT,LON,ALT",
                   help="home and start position; ALT in metres above sea level")
    p.add_argument("--heading", type=float, default=0.0, metavar="DEG", help="start course, compass degrees")
    p.add_argument("--start-alt", type=float, default=100.0, metavar="M", help="start height above home")
    p.add_argument("--speedup", type=float, default=1.0, metavar="K", help="simulated time runs K times faster")
    p.add_argument("--profile", choices=PROFILES, default="ardupilot-plane",
                   help="how items are stored (ardupilot-plane quantises as ArduPlane does)")
    p.add_argument("--boot-delay", type=float, default=0.0, metavar="S",
                   help="simulated seconds spent INITIALISING (uploads refused with MAV_MISSION_NO_SPACE)")
    p.add_argument("--airspeed", type=float, default=22.0, metavar="M/S", help="cruise speed")
    p.add_argument("--turn-radius", type=float, default=50.0, metavar="M", help="tightest turn the aircraft flies")
    p.add_argument("--lim-bank", type=float, default=0.0, metavar="DEG",
                   help="NAVL1_LIM_BANK: 0 (default) enlarges loiter radii with altitude as ArduPlane does")
    p.add_argument("--l1-period", type=float, default=17.0, metavar="S", help="NAVL1_PERIOD")
    p.add_argument("--wp-radius", type=float, default=50.0, metavar="M", help="WP_RADIUS")
    p.add_argument("--loss", type=float, default=0.0, metavar="P", help="drop each datagram, each way, with probability P")
    p.add_argument("--duplicate", type=float, default=0.0, metavar="P", help="send datagrams twice with probability P")
    p.add_argument("--reorder", type=float, default=0.0, metavar="P", help="swap a datagram with the next one with probability P")
    p.add_argument("--delay-ms", type=float, default=0.0, metavar="D", help="delay every datagram by D ms")
    p.add_argument("--seed", type=int, default=None, help="seed for the fault injection")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        vehicle = MockVehicle(listen=args.listen, outs=tuple(args.out), home=args.home, heading_deg=args.heading,
                              start_alt_m=args.start_alt, speedup=args.speedup, profile=args.profile,
                              boot_delay_s=args.boot_delay, airspeed_mps=args.airspeed,
                              turn_radius_m=args.turn_radius, lim_bank_deg=args.lim_bank, l1_period_s=args.l1_period,
                              wp_radius_m=args.wp_radius, loss=args.loss, duplicate=args.duplicate,
                              reorder=args.reorder, delay_ms=args.delay_ms, seed=args.seed)
        vehicle.bind()
    except ValueError as err:
        print(f"sitl_mock: {err}", file=sys.stderr)
        return 2
    except OSError as err:
        where = ", ".join([args.listen, *args.out])
        print(f"sitl_mock: cannot open {where}: {err.strerror}", file=sys.stderr)
        return 2
    print(f"listening on {vehicle.url}", flush=True)
    for url in vehicle.out_urls:
        print(f"sending to {url}", flush=True)
    try:
        vehicle.run()
    except KeyboardInterrupt:
        pass
    finally:
        vehicle.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
