"""Simulated traffic: one scripted target, reported as ADSB_VEHICLE like ArduPilot's SIM_ADSB.

The target starts at a position, course and speed and follows a script of course and
speed changes at simulated times (seconds from boot). It turns at `turn_rate_dps` and
changes speed at `accel_mps2`, as an aircraft does, rather than jumping. Reports go out
at `rate_hz` of simulated time with Gaussian position noise of `noise_m` (per axis) and
carry the position of `latency_s` ago with tslc (whole seconds since the fix) saying so.
The true track is kept, and so is the closest approach of the aircraft to it.
"""
from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass, field

from .geo import LocalPlane, compass_deg, maths_rad
from .wire import mavlink as C


@dataclass(frozen=True)
class TargetScript:
    lat: float
    lon: float
    heading_deg: float  # compass
    speed_mps: float
    turns: tuple[tuple[float, float], ...] = ()  # (sim time s, new compass course)
    speeds: tuple[tuple[float, float], ...] = ()  # (sim time s, new speed m/s)
    noise_m: float = 0.0
    rate_hz: float = 1.0
    latency_s: float = 0.0
    icao: int = 0xC0FFEE
    alt_m: float = 100.0  # AMSL
    turn_rate_dps: float = 3.0  # a rate-one turn
    accel_mps2: float = 1.0

    def __post_init__(self) -> None:
        if not (-90 <= self.lat <= 90 and -180 <= self.lon <= 180):
            raise ValueError(f"target: {self.lat}, {self.lon} is not a valid lat, lon")
        if not 0 <= self.speed_mps <= 1000 or any(not 0 <= s <= 1000 for _, s in self.speeds):
            raise ValueError("target speed: must be between 0 and 1000 m/s")
        for name in ("rate_hz", "turn_rate_dps", "accel_mps2"):
            if not getattr(self, name) > 0:
                raise ValueError(f"target {name}: must be > 0, got {getattr(self, name)}")
        if self.noise_m < 0 or not 0 <= self.latency_s <= 255:
            raise ValueError("target noise must be >= 0 and latency between 0 and 255 s")
        if not 0 <= self.icao <= 0xFFFFFF:
            raise ValueError(f"target ICAO address: {self.icao:#x} is not 24 bits")
        if any(t < 0 for t, _ in self.turns + self.speeds):
            raise ValueError("target turn and speed times: must be >= 0 (seconds from boot)")


@dataclass
class Traffic:
    script: TargetScript
    plane: LocalPlane
    rng: random.Random
    t: float = 0.0
    closest_m: float = math.inf  # closest approach of the aircraft to the true target
    closest_t: float | None = None
    history: deque = field(default_factory=lambda: deque(maxlen=20000))  # (t, e, n, psi, speed) a step

    def __post_init__(self) -> None:
        s = self.script
        self.e, self.n = self.plane.to_en(s.lat, s.lon)
        self.psi = maths_rad(s.heading_deg)
        self.speed = s.speed_mps
        self._course = self.psi
        self._speed_goal = self.speed
        self._turns = sorted(s.turns)
        self._speeds = sorted(s.speeds)
        self._next_report = 0.0
        self.history.append((0.0, self.e, self.n, self.psi, self.speed))

    def step(self, dt: float, aircraft_pos: tuple[float, float] | None) -> list:
        """Advance by dt; the ADSB_VEHICLE reports due now (at most one)."""
        self.t += dt
        while self._turns and self._turns[0][0] <= self.t:
            self._course = maths_rad(self._turns.pop(0)[1])
        while self._speeds and self._speeds[0][0] <= self.t:
            self._speed_goal = self._speeds.pop(0)[1]
        err = math.remainder(self._course - self.psi, 2 * math.pi)
        max_turn = math.radians(self.script.turn_rate_dps) * dt
        self.psi += max(-max_turn, min(max_turn, err))
        dv = self._speed_goal - self.speed
        self.speed += max(-self.script.accel_mps2 * dt, min(self.script.accel_mps2 * dt, dv))
        self.e += self.speed * math.cos(self.psi) * dt
        self.n += self.speed * math.sin(self.psi) * dt
        self.history.append((self.t, self.e, self.n, self.psi, self.speed))
        if aircraft_pos is not None:
            d = math.hypot(aircraft_pos[0] - self.e, aircraft_pos[1] - self.n)
            if d < self.closest_m:
                self.closest_m, self.closest_t = d, self.t
        if self.t + 1e-9 < self._next_report:
            return []
        self._next_report = self.t + 1.0 / self.script.rate_hz
        return [self._report()]

    def state_at(self, t: float) -> tuple[float, float, float, float]:
        """The true (e, n, psi, speed) at sim time t (the latest step at or before it)."""
        for row in reversed(self.history):
            if row[0] <= t + 1e-9:
                return row[1:]
        return self.history[0][1:]

    def _report(self):
        s = self.script
        e, n, psi, speed = self.state_at(self.t - s.latency_s)
        e += self.rng.gauss(0.0, s.noise_m) if s.noise_m else 0.0
        n += self.rng.gauss(0.0, s.noise_m) if s.noise_m else 0.0
        lat, lon = self.plane.to_latlon(e, n)
        flags = (C.ADSB_FLAGS_VALID_COORDS | C.ADSB_FLAGS_VALID_ALTITUDE | C.ADSB_FLAGS_VALID_HEADING
                 | C.ADSB_FLAGS_VALID_VELOCITY | C.ADSB_FLAGS_SIMULATED)
        return C.MAVLink_adsb_vehicle_message(
            s.icao, int(round(lat * 1e7)), int(round(lon * 1e7)), C.ADSB_ALTITUDE_TYPE_GEOMETRIC,
            int(round(s.alt_m * 1000)), int(round(compass_deg(psi) * 100)) % 36000,
            int(round(speed * 100)), 0, b"TARGET", C.ADSB_EMITTER_TYPE_LIGHT, int(round(s.latency_s)),
            flags, 0)
