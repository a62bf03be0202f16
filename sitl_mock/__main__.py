"""python -m sitl_mock --listen udpin:127.0.0.1:14550 [--out udpout:HOST:PORT ...] [options]: run the mock vehicle."""
from __future__ import annotations

import argparse
import sys

from .storage import PROFILES
from .traffic import TargetScript
from .vehicle import SITL_CALIBRATION, MockVehicle


def _home(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"--home {text!r}: expected LAT,LON,ALT")
    try:
        return tuple(float(p) for p in parts)  # type: ignore[return-value]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--home {text!r}: LAT, LON and ALT must be numbers") from None


def _numbers(option: str, text: str, count: int, what: str) -> tuple[float, ...]:
    parts = text.replace(":", ",").split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{option} {text!r}: {what} must be numbers") from None
    if len(values) != count:
        raise argparse.ArgumentTypeError(f"{option} {text!r}: expected {what}")
    return values


def _icao(text: str) -> int:
    try:
        return int(text, 0) if text.lower().startswith("0x") else int(text, 16)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--target-icao {text!r}: a 24-bit address in hex (e.g. C0FFEE)") from None


def target_script(args) -> TargetScript | None:
    """The --target* options as a TargetScript (None without --target); ValueError if they do not fit."""
    if args.target is None:
        if args.target_turn or args.target_speed:
            raise ValueError("--target-turn and --target-speed need --target")
        return None
    lat, lon, hdg, speed = args.target
    return TargetScript(lat, lon, hdg, speed, turns=tuple(args.target_turn), speeds=tuple(args.target_speed),
                        noise_m=args.target_noise, rate_hz=args.target_rate, latency_s=args.target_latency,
                        icao=args.target_icao, alt_m=args.home[2] + args.start_alt)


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
    p.add_argument("--like-sitl", action="store_true",
                   help="fly like ArduPlane SITL: its roll response, turn deficit, NAVL1_PERIOD and WP_LOITER_RAD "
                        "(SITL_CALIBRATION; overrides --l1-period)")
    p.add_argument("--wind", type=lambda v: _numbers("--wind", v, 2, "SPEED,FROM_DEG"), default=(0.0, 0.0),
                   metavar="SPEED,FROM_DEG", help="steady wind: m/s, and the compass direction it blows from "
                   "(as SIM_WIND_SPD, SIM_WIND_DIR; also settable as those PARAMs)")
    p.add_argument("--loss", type=float, default=0.0, metavar="P", help="drop each datagram, each way, with probability P")
    p.add_argument("--duplicate", type=float, default=0.0, metavar="P", help="send datagrams twice with probability P")
    p.add_argument("--reorder", type=float, default=0.0, metavar="P", help="swap a datagram with the next one with probability P")
    p.add_argument("--delay-ms", type=float, default=0.0, metavar="D", help="delay every datagram by D ms")
    p.add_argument("--seed", type=int, default=None, help="seed for the fault injection and the target's noise")
    t = p.add_argument_group("simulated traffic (sent as ADSB_VEHICLE; times are simulated seconds from boot)")
    t.add_argument("--target", type=lambda v: _numbers("--target", v, 4, "LAT,LON,HDG,SPEED"), default=None,
                   metavar="LAT,LON,HDG,SPEED", help="start position, compass course (deg) and speed (m/s)")
    t.add_argument("--target-turn", type=lambda v: _numbers("--target-turn", v, 2, "T_S:HDG_DEG"), action="append",
                   default=[], metavar="T_S:HDG_DEG", help="at T_S turn (at 3 deg/s) to course HDG_DEG; repeatable")
    t.add_argument("--target-speed", type=lambda v: _numbers("--target-speed", v, 2, "T_S:MPS"), action="append",
                   default=[], metavar="T_S:MPS", help="at T_S change speed (at 1 m/s^2) to MPS; repeatable")
    t.add_argument("--target-noise", type=float, default=0.0, metavar="SIGMA_M", help="position noise per axis")
    t.add_argument("--target-rate", type=float, default=1.0, metavar="HZ", help="reports per simulated second")
    t.add_argument("--target-latency", type=float, default=0.0, metavar="S",
                   help="each report gives the position S seconds old (tslc says so)")
    t.add_argument("--target-icao", type=_icao, default=0xC0FFEE, metavar="ADDR", help="ICAO address, hex")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        target = target_script(args)
        options = dict(start_alt_m=args.start_alt, speedup=args.speedup, profile=args.profile,
                       boot_delay_s=args.boot_delay, airspeed_mps=args.airspeed,
                       turn_radius_m=args.turn_radius, lim_bank_deg=args.lim_bank, l1_period_s=args.l1_period,
                       wp_radius_m=args.wp_radius, wind_mps=args.wind[0], wind_from_deg=args.wind[1],
                       loss=args.loss, duplicate=args.duplicate,
                       reorder=args.reorder, delay_ms=args.delay_ms, seed=args.seed)
        options.update(SITL_CALIBRATION if args.like_sitl else {})
        vehicle = MockVehicle(target=target, listen=args.listen, outs=tuple(args.out), home=args.home,
                              heading_deg=args.heading, **options)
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
