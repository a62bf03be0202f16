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
