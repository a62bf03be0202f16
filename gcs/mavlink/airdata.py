"""The EAS2TAS ratio a mission's airspeed is commanded with, and where it came from.

ArduPlane's airspeed (DO_CHANGE_SPEED type 0, AIRSPEED_CRUISE, VFR_HUD.airspeed) is
equivalent airspeed; it flies true airspeed TAS = EAS x EAS2TAS. A planned true
airspeed is therefore commanded as TAS / k, with k (docs/mavlink.md "Airspeed"):

1. measured on the link: true airspeed (GLOBAL_POSITION_INT velocity minus the WIND
   estimate) over VFR_HUD.airspeed in steady flight (`measure`), carried to the
   mission altitude with the ISA ratio; the vehicle's own ratio, whatever its
   airspeed source (a sensor, or the synthetic airspeed with ARSPD_USE 0);
2. otherwise ISA EAS2TAS at home AMSL + the mission altitude, home AMSL from the
   vehicle's HOME_POSITION or the `home_amsl_m` option (`--home-amsl`);
3. otherwise ISA at the mission altitude over sea level (stated as assumed).

The ISA model is ArduPilot's: AP_Baro::get_EAS2TAS_for_alt_amsl
(libraries/AP_Baro/AP_Baro_atmosphere.cpp), sqrt(rho0 / rho(h)) of the 1976 standard
atmosphere, which in the troposphere is the lapse-rate formula in `isa_eas2tas`.
"""
from __future__ import annotations

import math
import statistics
from dataclasses import dataclass

from gcs.mavlink.profiles import eas2tas_sq

MEASURED = "measured"
HOME_POSITION = "home position"
HOME_OPTION = "--home-amsl"
SEA_LEVEL = "assumed sea level"
SOURCES = (MEASURED, HOME_POSITION, HOME_OPTION, SEA_LEVEL)

# "Steady flight" for the measurement: a run of STEADY_SAMPLES consecutive samples in which
# the aircraft is flying (EAS >= MIN_AIRSPEED_MPS), level (|climb| <= MAX_CLIMB_MPS), not
# turning (course change <= MAX_TURN_RATE_DPS) and holding its airspeed (every EAS within
# AIRSPEED_SPREAD of the run's median). At ArduPlane's 4-10 Hz telemetry that is 2-5 s.
STEADY_SAMPLES = 20
MIN_AIRSPEED_MPS = 5.0
MAX_CLIMB_MPS = 0.5
MAX_TURN_RATE_DPS = 2.0
AIRSPEED_SPREAD = 0.01
# A measured ratio outside this range is a broken airspeed estimate, not an atmosphere
# (EAS2TAS is 1.0 at sea level and 1.17 at 3,000 m).
PLAUSIBLE = (0.9, 1.5)


def isa_eas2tas(alt_amsl_m: float) -> float:
    return math.sqrt(eas2tas_sq(alt_amsl_m))


@dataclass(frozen=True)
class AirSample:
    """One moment of telemetry: GLOBAL_POSITION_INT with the latest VFR_HUD and WIND."""

    time_s: float  # vehicle time (time_boot_ms)
    vn: float  # ground velocity north, east, down (m/s)
    ve: float
    vd: float
    alt_amsl_m: float
    alt_rel_m: float  # above home
    eas: float  # VFR_HUD.airspeed
    wind_n: float = 0.0  # wind velocity (towards), from WIND
    wind_e: float = 0.0
    wind_d: float = 0.0

    @property
    def tas(self) -> float:
        return math.sqrt((self.vn - self.wind_n) ** 2 + (self.ve - self.wind_e) ** 2 + (self.vd - self.wind_d) ** 2)

    @property
    def course(self) -> float:
        return math.atan2(self.ve, self.vn)


def air_sample(pos, hud, wind) -> AirSample:
    """The sample of a GLOBAL_POSITION_INT message with the latest VFR_HUD and WIND (or anything
    with WIND's direction, speed and speed_z)."""
    # WIND.direction is where the wind comes from (degrees); the vector blows the other way.
    d = math.radians(wind.direction)
    return AirSample(time_s=pos.time_boot_ms * 1e-3, vn=pos.vx * 0.01, ve=pos.vy * 0.01, vd=pos.vz * 0.01,
                     alt_amsl_m=pos.alt * 1e-3, alt_rel_m=pos.relative_alt * 1e-3, eas=hud.airspeed,
                     wind_n=-wind.speed * math.cos(d), wind_e=-wind.speed * math.sin(d), wind_d=wind.speed_z)


@dataclass(frozen=True)
class Measurement:
    ratio: float  # TAS / EAS, median over the steady run
    alt_amsl_m: float  # mean altitude of the run
    home_amsl_m: float  # GLOBAL_POSITION_INT alt - relative_alt
    samples: int


def _steady_pair(a: AirSample, b: AirSample) -> bool:
    dt = b.time_s - a.time_s
    if dt <= 0:
        return False
    turn = abs(math.remainder(b.course - a.course, 2 * math.pi))
    return math.degrees(turn) / dt <= MAX_TURN_RATE_DPS


def _steady(s: AirSample) -> bool:
    return s.eas >= MIN_AIRSPEED_MPS and abs(s.vd) <= MAX_CLIMB_MPS and math.isfinite(s.tas)


def measure(samples: list[AirSample]) -> Measurement | None:
    """The vehicle's TAS / EAS over its latest steady run of STEADY_SAMPLES samples, or None."""
    run: list[AirSample] = []
    best: list[AirSample] = []
    for s in samples:
        if _steady(s) and (not run or _steady_pair(run[-1], s)):
            run.append(s)
        else:
            run = [s] if _steady(s) else []
        if len(run) >= STEADY_SAMPLES:
            window = run[-STEADY_SAMPLES:]
            mid = statistics.median(x.eas for x in window)
            if all(abs(x.eas - mid) <= AIRSPEED_SPREAD * mid for x in window):
                best = window
    if not best:
        return None
    ratio = statistics.median(x.tas / x.eas for x in best)
    if not PLAUSIBLE[0] <= ratio <= PLAUSIBLE[1]:
        return None
    return Measurement(ratio, statistics.fmean(x.alt_amsl_m for x in best),
                       statistics.fmean(x.alt_amsl_m - x.alt_rel_m for x in best), len(best))


@dataclass(frozen=True)
class AirspeedRatio:
    """k = TAS / EAS at the mission altitude, and how it was found."""

    ratio: float
    source: str  # one of SOURCES
    detail: str

    def to_dict(self) -> dict:
        return {"ratio": round(self.ratio, 6), "source": self.source, "detail": self.detail}


def resolve(alt_rel_m: float, *, measured: Measurement | None = None, home_position_amsl_m: float | None = None,
            home_amsl_m: float | None = None) -> tuple[AirspeedRatio, float | None]:
    """The ratio for a mission flown `alt_rel_m` above home, and the home AMSL used (None if unknown).

    A measurement wins; HOME_POSITION is preferred to the option, which may be stale.
    """
    home, home_src = None, SEA_LEVEL
    if home_position_amsl_m is not None:
        home, home_src = home_position_amsl_m, HOME_POSITION
    elif home_amsl_m is not None:
        home, home_src = home_amsl_m, HOME_OPTION
    h = (home or 0.0) + alt_rel_m
    isa = isa_eas2tas(h)
    if measured is not None:
        # Carried from the altitude it was measured at to the mission's by the ISA ratio.
        h_m = measured.home_amsl_m + alt_rel_m
        k = measured.ratio * isa_eas2tas(h_m) / isa_eas2tas(measured.alt_amsl_m)
        carried = f", carried to {h_m:.0f} m AMSL by ISA" if abs(h_m - measured.alt_amsl_m) >= 1.0 else ""
        return AirspeedRatio(k, MEASURED, f"TAS/EAS {measured.ratio:.4f} over {measured.samples} steady samples "
                                          f"at {measured.alt_amsl_m:.0f} m AMSL{carried} (ISA there: "
                                          f"{isa_eas2tas(h_m):.4f})"), home
    where = {HOME_POSITION: f"home {home:.0f} m from the vehicle's HOME_POSITION" if home is not None else "",
             HOME_OPTION: f"home {home:.0f} m from --home-amsl" if home is not None else "",
             SEA_LEVEL: "home assumed at sea level"}[home_src]
    return AirspeedRatio(isa, home_src, f"ISA EAS2TAS at {h:.0f} m AMSL ({where} + {alt_rel_m:.0f} m)"), home


# --- the wind the vehicle reports ---------------------------------------------------------

WIND_SAMPLES = 10  # WIND messages averaged (1 s at the 10 Hz asked for)


@dataclass(frozen=True)
class WindReading:
    """The vehicle's wind estimate: the mean of its WIND messages (ardupilotmega 168) over a window.

    ArduPilot's WIND.direction is where the wind comes *from* (degrees, -180..180), as
    the scenario's `from_deg`; the mean is taken of the vectors, not of the angles.
    """

    speed_mps: float
    from_deg: float  # compass, [0, 360)
    samples: int
    spread_mps: float  # largest distance of one sample's vector from the mean
    source: str  # the vehicle it came from

    def note(self) -> str:
        return (f"wind {self.speed_mps:.1f} m/s from {self.from_deg:.0f} deg: the vehicle's WIND estimate "
                f"({self.source}, mean of {self.samples} messages, spread {self.spread_mps:.1f} m/s)")


def mean_wind(messages: list[tuple[float, float]], source: str) -> WindReading:
    """The WindReading of (direction_deg, speed_mps) pairs as WIND carries them; at least one."""
    if not messages:
        raise ValueError("no WIND messages to average")
    # Vector components of where the wind comes from, (north, east).
    vecs = [(s * math.cos(math.radians(d)), s * math.sin(math.radians(d))) for d, s in messages]
    n = statistics.fmean(v[0] for v in vecs)
    e = statistics.fmean(v[1] for v in vecs)
    spread = max(math.hypot(v[0] - n, v[1] - e) for v in vecs)
    speed = math.hypot(n, e)
    from_deg = math.degrees(math.atan2(e, n)) % 360.0 if speed > 0 else 0.0
    return WindReading(speed, from_deg, len(messages), spread, source)
