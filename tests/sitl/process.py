"""ArduPlane SITL as a child process, and a monitor link to it that keeps simulated time.

The simulation's own clock is the autopilot's `time_boot_ms`; every wait here is bounded
twice, in simulated seconds (what the flight needs) and in wall seconds (so a stuck or
starved SITL fails with a clear message instead of hanging). `SitlError` is an
AssertionError so a test that meets one fails rather than errors.
"""
from __future__ import annotations

import ctypes
import math
import os
import random
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

ENV_VAR = "ARDUPLANE"
BASE_PORT = 5760  # SERIAL0; SERIAL1 (for gcs) is +2; -I N adds 10 N
MONITOR_SYSTEM, MONITOR_COMPONENT = 254, 191
WALL_FLOOR_S = 60.0  # every wait may take this much wall time...
MIN_RATE = 2.0  # ...plus its simulated time at twice real time: generous on a busy machine
INITIALISING = 16  # ArduPlane custom_mode while it initialises
# Telemetry on the monitor link, simulated Hz (SET_MESSAGE_INTERVAL).
STREAMS = {"GLOBAL_POSITION_INT": 10.0, "GPS_RAW_INT": 2.0, "MISSION_CURRENT": 5.0, "SYSTEM_TIME": 5.0,
           "VFR_HUD": 5.0, "ATTITUDE": 10.0, "WIND": 1.0}


class SitlError(AssertionError):
    """SITL did not start, answer or fly as expected (the message says which and how far it got)."""


def binary_from_env() -> Path | None:
    value = os.environ.get(ENV_VAR)
    return Path(value).expanduser().resolve() if value else None


LONG_VAR = "GCS_SITL_LONG"


def long_flights() -> bool:
    """Whether the longer SITL flights run too (`GCS_SITL_LONG=1`): CI flies the short set, so the
    suite stays within its 15 minutes on 2 cores; the long ones repeat what the mock tests and the
    short flights already show on another axis (abort, still-air miss, a second case at altitude)."""
    return os.environ.get(LONG_VAR) == "1"


def check_binary(path: Path, timeout_s: float = 20.0) -> None:
    """Raise SitlError unless `path --help` runs and exits 0."""
    try:
        run = subprocess.run([str(path), "--help"], capture_output=True, timeout=timeout_s)
    except (OSError, subprocess.TimeoutExpired) as err:
        raise SitlError(f"{ENV_VAR}={path} does not run: {err}") from None
    if run.returncode != 0:
        tail = (run.stdout + run.stderr).decode(errors="replace")[-400:]
        raise SitlError(f"{ENV_VAR}={path} --help exited {run.returncode}: {tail}")


def free_instance(start: int = 1, stop: int = 200) -> int:
    """An instance number whose TCP ports are free now (other SITLs may run on this machine)."""
    for n in random.Random().sample(range(start, stop), stop - start):
        try:
            for port in (BASE_PORT + 10 * n, BASE_PORT + 2 + 10 * n, BASE_PORT + 3 + 10 * n):
                with socket.socket() as s:
                    s.bind(("127.0.0.1", port))
        except OSError:
            continue
        return n
    raise SitlError(f"no free SITL instance number between {start} and {stop}")


def _die_with_parent() -> None:
    """In the child: SIGTERM when the process that started SITL dies (Linux), so a killed
    test run never leaves a simulation running."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def wall_bound(sim_s: float, speedup: float) -> float:
    return WALL_FLOOR_S + sim_s / min(MIN_RATE, speedup)


@dataclass
class Telemetry:
    """What the monitor has heard; `track` grows only while `recording`."""

    boot_ms: int = 0
    custom_mode: int = INITIALISING
    armed: bool = False
    fix_type: int = 0
    ekf_gps: bool = False
    mission_current: int = -1
    current_changed_ms: int | None = None  # boot time of the first report of the latest seq
    reached: list[tuple[int, int]] = field(default_factory=list)  # (seq, boot ms)
    texts: list[str] = field(default_factory=list)
    position: dict | None = None
    airspeed: float | None = None
    throttle: float | None = None  # VFR_HUD.throttle, %
    roll_deg: float | None = None  # ATTITUDE.roll, positive right
    wind: tuple[float, float] | None = None  # (from direction deg, speed m/s)
    recording: bool = False
    track: list[dict] = field(default_factory=list)


class Sitl:
    """One ArduPlane SITL instance in `workdir`, with the monitor on SERIAL0."""

    def __init__(self, binary: Path, workdir: Path, *, instance: int, home: tuple[float, float, float, float],
                 speedup: float = 50.0, defaults: Path | None = None):
        self.binary = Path(binary)
        self.workdir = Path(workdir)
        self.instance = instance
        self.home = home  # lat, lon, alt AMSL, heading
        self.speedup = speedup
        self.defaults = defaults or self.binary.parent / "plane.parm"
        self.proc: subprocess.Popen | None = None
        self.conn = None
        self.tm = Telemetry()
        self._log = None

    @property
    def gcs_url(self) -> str:
        return f"tcp:127.0.0.1:{BASE_PORT + 2 + 10 * self.instance}"

    # --- lifecycle ---------------------------------------------------------------------
    def start(self) -> "Sitl":
        if not self.binary.is_file() or not os.access(self.binary, os.X_OK):
            raise SitlError(f"{ENV_VAR}={self.binary} is not an executable file")
        self.workdir.mkdir(parents=True, exist_ok=True)
        lat, lon, alt, hdg = self.home
        cmd = [str(self.binary), "--model", "plane", "--speedup", f"{self.speedup:g}",
               "--home", f"{lat:.7f},{lon:.7f},{alt:g},{hdg:g}", "--defaults", str(self.defaults),
               "-I", str(self.instance)]
        self._log = open(self.workdir / "sitl.log", "wb")
        self.proc = subprocess.Popen(cmd, cwd=self.workdir, stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, preexec_fn=_die_with_parent)
        self._connect(BASE_PORT + 10 * self.instance, timeout_s=30.0)
        return self

    def _connect(self, port: int, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            self._check_alive("starting")
            try:
                conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=MONITOR_SYSTEM,
                                                  source_component=MONITOR_COMPONENT, autoreconnect=False,
                                                  retries=0)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise SitlError(f"SITL instance {self.instance} never listened on tcp:{port} "
                                    f"within {timeout_s:g} s: {self.output_tail()}") from None
                time.sleep(0.2)
        conn.mav = mavlink.MAVLink(conn, srcSystem=MONITOR_SYSTEM, srcComponent=MONITOR_COMPONENT)
        conn.mav.robust_parsing = True
        self.conn = conn

    def stop(self) -> None:
        if self.conn is not None:
            try:
                self.conn.close()
            except OSError:
                pass
            self.conn = None
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        if self._log is not None:
            self._log.close()
            self._log = None

    def __enter__(self) -> "Sitl":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def output_tail(self, n: int = 600) -> str:
        try:
            text = (self.workdir / "sitl.log").read_bytes()[-n:].decode(errors="replace")
        except OSError:
            return "(no output)"
        return text.strip().replace("\n", " | ") or "(no output)"

    def _check_alive(self, doing: str) -> None:
        if self.proc is not None and self.proc.poll() is not None:
            raise SitlError(f"SITL exited with code {self.proc.returncode} while {doing}: {self.output_tail()}")

    # --- receiving ---------------------------------------------------------------------
    def pump(self, timeout_s: float = 0.05) -> None:
        """Read everything waiting (at least one wait of timeout_s) into the telemetry."""
        msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        while msg is not None:
            self._take(msg)
            msg = self.conn.recv_match(blocking=False)

    def _take(self, msg) -> None:
        tm, kind = self.tm, msg.get_type()
        if kind == "BAD_DATA" or msg.get_srcSystem() != 1:
            return
        t = getattr(msg, "time_boot_ms", None)
        if t is not None and kind in ("GLOBAL_POSITION_INT", "SYSTEM_TIME"):
            tm.boot_ms = max(tm.boot_ms, t)
        if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
            tm.custom_mode = msg.custom_mode
            tm.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        elif kind == "GPS_RAW_INT":
            tm.fix_type = msg.fix_type
        elif kind == "STATUSTEXT":
            tm.texts.append(msg.text)
            if "is using GPS" in msg.text:
                tm.ekf_gps = True
        elif kind == "MISSION_CURRENT":
            if msg.seq != tm.mission_current:
                tm.mission_current, tm.current_changed_ms = msg.seq, tm.boot_ms
        elif kind == "MISSION_ITEM_REACHED":
            tm.reached.append((msg.seq, tm.boot_ms))
        elif kind == "VFR_HUD":
            tm.airspeed, tm.throttle = msg.airspeed, msg.throttle
        elif kind == "ATTITUDE":
            tm.roll_deg = math.degrees(msg.roll)
        elif kind == "WIND":
            tm.wind = (msg.direction % 360.0, msg.speed)
        elif kind == "GLOBAL_POSITION_INT":
            pos = {"time_boot_ms": msg.time_boot_ms, "lat": msg.lat * 1e-7, "lon": msg.lon * 1e-7,
                   "alt_m": msg.relative_alt * 1e-3, "vn": msg.vx * 0.01, "ve": msg.vy * 0.01, "airspeed": tm.airspeed,
                   "throttle": tm.throttle, "roll_deg": tm.roll_deg}
            tm.position = pos
            if tm.recording:
                tm.track.append(pos)

    def wait(self, done: Callable[[], bool], sim_s: float, what: str, wall_s: float | None = None) -> None:
        """Pump until done(); SitlError after sim_s simulated or the wall bound, whichever first."""
        wall_s = wall_s if wall_s is not None else wall_bound(sim_s, self.speedup)
        start_ms, deadline = self.tm.boot_ms, time.monotonic() + wall_s
        while not done():
            self._check_alive(what)
            if self.tm.boot_ms - start_ms > 1000.0 * sim_s:
                raise SitlError(f"{what}: not done within {sim_s:g} s simulated "
                                f"(boot time {self.tm.boot_ms / 1000:.1f} s); {self._state()}")
            if time.monotonic() > deadline:
                raise SitlError(f"{what}: not done within {wall_s:g} s wall time (simulated "
                                f"{(self.tm.boot_ms - start_ms) / 1000:.1f} s of {sim_s:g} s); {self._state()}")
            self.pump()

    def _state(self) -> str:
        tm = self.tm
        return (f"mode {tm.custom_mode}, armed {tm.armed}, GPS fix {tm.fix_type}, EKF on GPS {tm.ekf_gps}, "
                f"mission item {tm.mission_current}, last messages {tm.texts[-3:]}")

    def sleep_sim(self, sim_s: float, what: str) -> None:
        end = self.tm.boot_ms + 1000.0 * sim_s
        self.wait(lambda: self.tm.boot_ms >= end, sim_s + 5.0, what)

    # --- sending -----------------------------------------------------------------------
    def request_streams(self) -> None:
        for name, hz in STREAMS.items():
            msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
            self.conn.mav.command_long_send(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id,
                                            1e6 / hz, 0, 0, 0, 0, 0)

    def heartbeat(self) -> None:
        self.conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def set_param(self, name: str, value: float, sim_s: float = 10.0) -> None:
        """PARAM_SET until the vehicle echoes the value."""
        echoed: list[float] = []

        def hook(_conn, msg) -> None:
            if msg.get_type() == "PARAM_VALUE" and msg.param_id == name:
                echoed.append(msg.param_value)

        self.conn.message_hooks.append(hook)
        try:
            for _ in range(5):
                self.conn.mav.param_set_send(1, 1, name.encode(), float(value),
                                             mavlink.MAV_PARAM_TYPE_REAL32)
                try:
                    self.wait(lambda: any(abs(v - value) <= 1e-4 * max(1.0, abs(value)) for v in echoed),
                              sim_s / 5, f"setting {name} = {value:g}", wall_s=10.0)
                    return
                except SitlError:
                    continue
            raise SitlError(f"setting {name} = {value:g}: the vehicle answered {echoed[-3:] or 'nothing'}")
        finally:
            self.conn.message_hooks.remove(hook)

    def command(self, command: int, *params: float, what: str) -> None:
        """COMMAND_LONG until COMMAND_ACK accepted (repeated while unanswered)."""
        results: list[int] = []

        def hook(_conn, msg) -> None:
            if msg.get_type() == "COMMAND_ACK" and msg.command == command:
                results.append(msg.result)

        p = list(params) + [0.0] * (7 - len(params))
        self.conn.message_hooks.append(hook)
        try:
            for _ in range(5):
                self.conn.mav.command_long_send(1, 1, command, 0, *p)
                try:
                    self.wait(lambda: bool(results), 2.0, what, wall_s=10.0)
                except SitlError:
                    continue
                if results[-1] == mavlink.MAV_RESULT_ACCEPTED:
                    return
                results.clear()
                self.sleep_sim(1.0, what)
            raise SitlError(f"{what}: command {command} not accepted (results {results}); {self._state()}")
        finally:
            self.conn.message_hooks.remove(hook)

    def set_current(self, seq: int) -> None:
        """The MISSION_SET_CURRENT message: unlike the command, it resets the cross-track origin first."""
        self.conn.mav.mission_set_current_send(1, 1, seq)
