"""The loop's inputs from a real link: one MAVLink Vehicle, its telemetry, ADS-B and missions; and a track file.

The clock is the vehicle's boot time from GLOBAL_POSITION_INT, so a sped-up mock runs
the loop in simulated seconds. An ADS-B report's time is that clock at receipt minus
its `tslc`. The air data (VFR_HUD, WIND, HOME_POSITION) are asked for at 10 Hz when the
link opens; `air` gives the EAS2TAS ratio a mission is commanded with, measured on the
latest steady run of that telemetry when there is one (gcs/mavlink/airdata.py).
"""
from __future__ import annotations

import time
from collections import deque
from typing import Any, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.errors import LinkError, TransferError, TransferFailure
from gcs.live.loop import VehicleState
from gcs.live.observations import Observation, from_adsb
from gcs.mavlink import airdata
from gcs.mavlink.airdata import AirSample, AirspeedRatio, air_sample
from gcs.mavlink.items import FENCE, MISSION
from gcs.mavlink.link import Vehicle
from gcs.mavlink.mission import Mission

NAV_LAST = 95  # MAV_CMD ids up to MAV_CMD_NAV_LAST are navigation commands
ACTIVATE_RESEND_S = 0.5
ACTIVATE_TIMEOUT_S = 5.0
QUIET_S = 10.0  # wall seconds without telemetry before the link counts as lost
RTL_MODE = 11  # ArduPlane's custom_mode of RTL
AIR_SAMPLES = 200  # telemetry kept for the EAS2TAS measurement (20 s at 10 Hz)


class MavlinkLink:
    def __init__(self, url: str, *, adsb_icao: int | None = None, on_message: Callable[[str, Any], None] | None = None,
                 timeout_s: float = 10.0, verify: bool = True, label: str = "", profile: str = "ardupilot-plane",
                 upload_deadline_s: float | None = None):
        self.adsb_icao = adsb_icao
        self.upload_deadline_s = upload_deadline_s  # per upload (with its read-back), not for the session
        self.forward = on_message
        self.verify = verify
        self._now: float | None = None
        self._state: VehicleState | None = None
        self._armed = False
        self._mode: int | None = None
        self._airspeed = None
        self._wind: tuple[float, float] | None = None
        self._hud = self._wind_msg = None
        self._home_position: float | None = None
        self._home: tuple[float, float] | None = None
        self._air: deque[AirSample] = deque(maxlen=AIR_SAMPLES)
        self._obs: list[tuple[float, Observation]] = []
        self._reached: list[int] = []
        self.mission_seq: int | None = None
        self._current_seen: set[int] = set()  # MISSION_CURRENT seqs since the last activation began
        self._last_rx = time.monotonic()
        self.vehicle = Vehicle.connect(url, timeout_s=timeout_s, on_message=self._message, label=label,
                                       profile=profile)
        self.vehicle.air_data(0.0)  # only asks for the streams and HOME_POSITION; they arrive in poll

    def close(self) -> None:
        self.vehicle.close()

    # --- messages ---------------------------------------------------------------------------
    def _message(self, direction: str, msg: Any) -> None:
        if self.forward is not None:
            self.forward(direction, msg)
        if direction != "rx":
            return
        kind = msg.get_type()
        if kind == "GLOBAL_POSITION_INT":
            self._now = msg.time_boot_ms / 1000.0
            self._last_rx = time.monotonic()
            ws = self._wind
            self._state = VehicleState(
                t=self._now, lat=msg.lat / 1e7, lon=msg.lon / 1e7, alt_m=msg.relative_alt / 1000.0,
                home_amsl_m=(msg.alt - msg.relative_alt) / 1000.0, ve=msg.vy / 100.0, vn=msg.vx / 100.0,
                heading_deg=0.0 if msg.hdg == 65535 else msg.hdg / 100.0, armed=self._armed,
                airspeed_mps=self._airspeed, wind_from_deg=ws[0] if ws else None, wind_mps=ws[1] if ws else None)
            if self._hud is not None and self._wind_msg is not None:
                self._air.append(air_sample(msg, self._hud, self._wind_msg))
        elif kind == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            self._armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            self._mode = msg.custom_mode
        elif kind == "VFR_HUD":
            self._airspeed, self._hud = float(msg.airspeed), msg
        elif kind == "WIND":
            self._wind, self._wind_msg = (float(msg.direction) % 360.0, float(msg.speed)), msg
        elif kind == "HOME_POSITION":
            self._home_position = msg.altitude / 1000.0
            self._home = (msg.latitude / 1e7, msg.longitude / 1e7)
        elif kind == "MISSION_CURRENT":
            self.mission_seq = msg.seq
            self._current_seen.add(msg.seq)
        elif kind == "MISSION_ITEM_REACHED":
            self._reached.append(msg.seq)
        elif kind == "ADSB_VEHICLE" and self.adsb_icao is not None and self._now is not None:
            obs = from_adsb(msg, self.adsb_icao, self._now)
            if obs is not None:
                self._obs.append((self._now, obs))

    # --- the Link interface --------------------------------------------------------------------
    def poll(self, duration_s: float) -> None:
        self.vehicle.listen(duration_s)
        if time.monotonic() - self._last_rx > QUIET_S:
            raise LinkError(f"no GLOBAL_POSITION_INT from {self.vehicle.label} for {QUIET_S:g} s")

    def now(self) -> float | None:
        return self._now

    def state(self) -> VehicleState | None:
        return self._state

    def observations(self) -> list[tuple[float, Observation]]:
        out, self._obs = self._obs, []
        return out

    def reached(self) -> list[int]:
        return list(self._reached)

    def home(self) -> tuple[float, float] | None:
        """The vehicle's home from HOME_POSITION (asked for again, for up to 1 s, if none came yet)."""
        if self._home is None:
            self.vehicle.air_data(0.0)  # asks for HOME_POSITION (and the air-data streams)
            end = time.monotonic() + 1.0
            while self._home is None and time.monotonic() < end:
                self.vehicle.listen(0.05)
        return self._home

    def rtl(self) -> None:
        self.vehicle.command(mavlink.MAV_CMD_DO_SET_MODE, (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RTL_MODE),
                             "set mode RTL")

    def air(self, alt_rel_m: float) -> AirspeedRatio:
        """EAS2TAS at `alt_rel_m` above home: measured in steady flight, else ISA at the vehicle's home
        (HOME_POSITION, else GLOBAL_POSITION_INT's alt - relative_alt, the same figure)."""
        home = self._home_position
        if home is None and self._state is not None:
            home = self._state.home_amsl_m
        return airdata.resolve(alt_rel_m, measured=airdata.measure(list(self._air)), home_position_amsl_m=home)[0]

    def upload(self, mission: Mission, fence: list | None) -> None:
        v = self.vehicle
        if self.upload_deadline_s is not None:
            v.deadline = v.clock() + self.upload_deadline_s
        try:
            for items, kind in [(mission.items, MISSION)] + ([(fence, FENCE)] if fence else []):
                v.upload(items, kind)
                if self.verify:
                    v.verify(items, kind)
        finally:
            v.deadline = None

    def activate(self, mission: Mission, first: bool, first_seq: int) -> None:
        """Start the first mission (AUTO, arm, MISSION_START); later ones, and a first one replacing
        a mission the vehicle already flies armed in AUTO, by MISSION_SET_CURRENT. Returns once
        MISSION_CURRENT shows the new path's first navigation item."""
        nav = next(i.seq for i in mission.items if i.seq >= first_seq and i.command <= NAV_LAST)
        # Any report of the item counts: a short first leg may be done (and the next item
        # current) before the first poll here, or even while start() waits for its acks.
        self.mission_seq, self._current_seen = None, set()
        if first and self._armed and self._mode == self.vehicle.profile.auto_mode:
            first = False  # already flying a mission: replace it in flight like any later one
        if first:
            self.vehicle.start()
        deadline = time.monotonic() + ACTIVATE_TIMEOUT_S
        while True:
            if not first:
                self.vehicle.set_current(first_seq)
            resend = time.monotonic() + ACTIVATE_RESEND_S
            while time.monotonic() < resend:
                self.vehicle.listen(0.01)
                if nav in self._current_seen:
                    self._reached = []
                    return
            if time.monotonic() > deadline:
                raise TransferError(f"{self.vehicle.label} did not show item {nav} as current within "
                                    f"{ACTIVATE_TIMEOUT_S:g} s of MISSION_SET_CURRENT", TransferFailure.TIMEOUT)


class TrackSource:
    """A file of fixes played as a live feed: its first fix at the loop's first call, the rest as
    their times come, all moved onto the loop clock."""

    def __init__(self, fixes: list[Observation]):
        self._raw = list(fixes)
        self._offset: float | None = None
        self._next = 0

    def due(self, now: float) -> list[Observation]:
        if not self._raw:
            return []
        if self._offset is None:
            self._offset = now - self._raw[0].time
        out = []
        # In file order (a file may hold late or repeated fixes: the gate judges them).
        while self._next < len(self._raw) and self._raw[self._next].time + self._offset <= now:
            o = self._raw[self._next]
            out.append(o.model_copy(update={"time": o.time + self._offset}))
            self._next += 1
        return out
