"""argparse types for the numbers commands take: a bad value is argparse's one-line
usage error (exit 2), never a traceback or a silently ignored option. Rules between
options (one needing another) raise gcs.errors.UsageError, exit 2 too."""
from __future__ import annotations

import argparse
import math


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def finite(text: str) -> float:
    return _number(text)


def positive(text: str) -> float:
    """A finite number > 0 (time budgets, timeouts, speed-ups)."""
    value = _number(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


def bounded(low: float, high: float):
    """A finite number in [low, high]."""
    def parse(text: str) -> float:
        value = _number(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text!r} is outside {low:g}..{high:g}")
        return value
    return parse


def integer(low: int, high: int):
    """An integer in [low, high] (ports, MAVLink ids, worker counts)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text!r} is outside {low}..{high}")
        return value
    return parse


def connection(text: str) -> str:
    """A MAVLink connection string gcs can open (its syntax only: no socket is opened)."""
    from gcs.errors import LinkError
    from gcs.mavlink.link import parse_url
    try:
        parse_url(text)
    except LinkError as err:
        raise argparse.ArgumentTypeError(err.reason) from None
    return text


def vehicle_limits(p: argparse.ArgumentParser, default: str | None) -> None:
    """--profile, --lim-bank and --home-amsl: the vehicle a plan is made for (as `gcs upload` takes them)."""
    from gcs.mavlink.profiles import PROFILE_NAMES
    p.add_argument("--profile", choices=PROFILE_NAMES, default=default,
                   help="plan for this vehicle: arcs around airspaces on radii it stores as loiters "
                        "(default: no vehicle, any radius)")
    p.add_argument("--lim-bank", type=bounded(0, 89), default=0.0, metavar="DEG",
                   help="the vehicle's NAVL1_LIM_BANK (0 = loiter radii scale with altitude)")
    p.add_argument("--home-amsl", type=finite, default=0.0, metavar="M",
                   help="home elevation above sea level, for the loiter radius scaling")


def limits_for(args, scenario):
    """The VehicleLimits of args.profile at the scenario's altitude, or None without a profile."""
    if getattr(args, "profile", None) is None:
        return None
    from gcs.mavlink.profiles import get_profile
    prof = get_profile(args.profile, lim_bank_deg=args.lim_bank, home_amsl_m=args.home_amsl)
    return prof.limits(scenario.altitude_m())
