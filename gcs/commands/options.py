"""argparse types for the numbers commands take: a bad value is argparse's one-line
usage error (exit 2), never a traceback or a silently ignored option. Rules between
options (one needing another) raise gcs.errors.UsageError, exit 2 too."""
from __future__ import annotations

import argparse
import math

from gcs.errors import UsageError
from gcs.vehicle import turn_limits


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


def airframe(p: argparse.ArgumentParser, roll_limit: bool = True) -> None:
    """--turn-gain, --l1-period and --roll-limit: the airframe's turn (docs/mavlink.md "Turn deficit"),
    for the planner's limits and the mission builder. Unset: a coordinated turn, no roll limit checked.
    The roll limit is checked on the mission, so commands that build none take only the first two."""
    p.add_argument("--turn-gain", type=bounded(0.3, 1.0), default=None, metavar="G",
                   help="lateral acceleration the airframe achieves over g tan(roll), measured in steady turns "
                        "(e.g. 0.73 for ArduPlane SITL's plane); below 1 loiters are commanded tighter so they "
                        "settle on the planned circle (default 1)")
    p.add_argument("--l1-period", type=bounded(1.0, 60.0), default=None, metavar="S",
                   help="the vehicle's NAVL1_PERIOD, with --turn-gain (default ArduPlane's 17)")
    if not roll_limit:
        return
    p.add_argument("--roll-limit", type=bounded(5.0, 89.0), default=None, metavar="DEG",
                   help="the vehicle's ROLL_LIMIT_DEG: a turn needing more bank is refused "
                        "(default: not checked, a warning past 45)")


def airframe_options(args) -> dict[str, float]:
    """The airframe options given, by build_mission's names (turn_gain, l1_period_s, roll_limit_deg)."""
    given = {"turn_gain": getattr(args, "turn_gain", None), "l1_period_s": getattr(args, "l1_period", None),
             "roll_limit_deg": getattr(args, "roll_limit", None)}
    return {k: v for k, v in given.items() if v is not None}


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
    airframe(p, roll_limit=False)  # no mission is built here: the roll limit is checked where one is


def limits_for(args, scenario):
    """The VehicleLimits of args.profile at the scenario's altitude, or None without a profile
    (the airframe options need one: UsageError)."""
    given = airframe_options(args)
    if getattr(args, "profile", None) is None:
        if given:
            flags = {"turn_gain": "--turn-gain", "l1_period_s": "--l1-period"}
            raise UsageError(f"{' and '.join(flags[k] for k in given)}: the airframe of the vehicle a plan is made for; "
                             "add --profile ardupilot-plane")
        return None
    from gcs.mavlink.profiles import get_profile
    turn = turn_limits(given, scenario)
    speed = turn.pop("speed_mps", None)
    prof = get_profile(args.profile, lim_bank_deg=args.lim_bank, home_amsl_m=args.home_amsl, **turn)
    return prof.limits(scenario.altitude_m(), speed_mps=speed)
