"""The mock vehicle: a UDP socket loop around the mission server and the autopilot.

udpin semantics as SITL: the vehicle binds the address and talks to whoever sent
to it last (telemetry, events). Direct answers (mission protocol, COMMAND_ACK,
PARAM_VALUE) go to the address the request came from, and upload item requests
to the uploading client, so two clients can be told apart.

Each `outs` address (udpout:HOST:PORT, as SITL's --out) gets its own socket and
every telemetry and event message from the start, whether or not anyone has
spoken yet: that is how a ground station listening on 14550 finds a vehicle.
Whatever comes back on that socket is served like any other client, and the
answers go back through the same socket.

Simulated time runs `speedup` times faster than wall time, in fixed steps of
`sim_step_s`; if the host cannot keep up, simulated time runs slower (time_boot_ms
in every message is simulated time, so clients never need the wall clock).
Mission-protocol timers (re-request after 1 s, cancel after 8 s) run on wall time,
as a ground station's do.
"""
from __future__ import annotations

import math
import random
import select
import socket
import threading
import time
from dataclasses import dataclass, replace

from . import aircraft, params, telemetry
from .autopilot import MODE_NAMES, Autopilot, NavSettings
from .faults import Faults, FaultyPipe
from .geo import LocalPlane, maths_rad
from .guidance import L1Params
from .protocol import MissionServer, Peer
from .storage import FENCE, MISSION, PROFILES
from .traffic import TargetScript, Traffic
from .wire import Codec, Endpoint, mavlink

C = mavlink


# Settings that make the mock fly like ArduPlane 4.7 SITL with its plane.parm (NAVL1_PERIOD 15,
# WP_LOITER_RAD 80): it reverses its bank in about 2 s and flies 150 m loiters about 6.5 m wide
# (docs/sitl_mock.md "Calibrated against ArduPlane SITL"). The defaults stay the kinder vehicle.
SITL_CALIBRATION = {"roll_tau_s": 0.4, "turn_gain": 0.73, "l1_period_s": 15.0, "loiter_radius_m": 80.0}


@dataclass
class VehicleConfig:
    listen: str = "udpin:127.0.0.1:14550"
    outs: tuple[str, ...] = ()  # udpout:HOST:PORT ground stations sent to unasked
    home: tuple[float, float, float] = (-35.363262, 149.165237, 584.0)  # lat, lon, alt AMSL
    heading_deg: float = 0.0  # compass course at the start
    start_alt_m: float = 100.0  # start height above home
    speedup: float = 1.0
    profile: str = "ardupilot-plane"
    boot_delay_s: float = 0.0  # simulated seconds in INITIALISING (uploads refused)
    airspeed_mps: float = 22.0
    turn_radius_m: float = 50.0
    lim_bank_deg: float = 0.0
    l1_period_s: float = 17.0  # NAVL1_PERIOD
    roll_tau_s: float = 0.3  # bank response: first-order lag...
    roll_rate_dps: float = 0.0  # ...at most this fast (0: no limit)...
    turn_gain: float = 1.0  # ...reaching this much of the demanded turn in steady state
    wp_radius_m: float = 50.0
    loiter_radius_m: float = 60.0
    wind_mps: float = 0.0  # SIM_WIND_SPD: steady wind at every height ...
    wind_from_deg: float = 0.0  # ... SIM_WIND_DIR: the compass direction it blows from
    wind_message: bool = True  # False: a vehicle with no WIND message at all (no wind estimate, as PX4)
    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    delay_ms: float = 0.0
    seed: int | None = None
    request_resend_s: float = 1.0  # ask again for an item that has not come (wall s)
    upload_timeout_s: float = 8.0  # cancel an upload after this long without an item (wall s)
    sim_step_s: float = 0.02
    position_rate_hz: float = 10.0  # simulated-time rate of GLOBAL_POSITION_INT ...
    air_data_rate_hz: float = 4.0  # ... of VFR_HUD and WIND (ArduPlane's SRn_EXTRA2 / _EXTRA3 streams) ...
    max_wall_rate_hz: float = 100.0  # ... but never more often than this in wall time
    target: TargetScript | None = None  # simulated traffic, sent as ADSB_VEHICLE

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ValueError(f"profile: {self.profile!r} is not one of {', '.join(PROFILES)}")
        for name in ("speedup", "airspeed_mps", "turn_radius_m", "sim_step_s", "position_rate_hz", "air_data_rate_hz",
                     "max_wall_rate_hz", "request_resend_s", "upload_timeout_s", "l1_period_s", "turn_gain"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)}")
        for name in ("boot_delay_s", "wp_radius_m", "loiter_radius_m", "delay_ms", "roll_tau_s", "roll_rate_dps"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)}")
        if not (math.isfinite(self.wind_mps) and math.isfinite(self.wind_from_deg)):
            raise ValueError(f"wind: speed and direction must be finite, got {self.wind_mps}, {self.wind_from_deg}")
        if not 0 <= self.wind_mps < self.airspeed_mps:
            # At or above the airspeed the aircraft cannot hold a course against it.
            raise ValueError(f"wind_mps: must be >= 0 and below the airspeed {self.airspeed_mps:g} m/s, "
                             f"got {self.wind_mps:g}")
        lat, lon, _ = self.home
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise ValueError(f"home: {self.home} is not a valid lat, lon, alt")
        Endpoint.parse(self.listen)
        for url in self.outs:
            Endpoint.parse(url, "udpout")
        Faults(self.loss, self.duplicate, self.reorder, self.delay_ms / 1000.0)




class MockVehicle:
    """A fixed-wing MAVLink vehicle behaving like ArduPlane. Start it with start() or `with`."""

    def __init__(self, listen: str = "udpin:127.0.0.1:14550", **options):
        self.config = VehicleConfig(listen=listen, **options)
        cfg = self.config
        self._endpoint = Endpoint.parse(cfg.listen)
        self._out_endpoints = [Endpoint.parse(url, "udpout") for url in cfg.outs]
        self._out_addrs: list[tuple] = []  # resolved (host, port) of each --out, in order
        self._out_socks: list[socket.socket] = []
        self._via: dict[tuple, socket.socket] = {}  # address -> the socket that last heard from it
        self._codec = Codec()
        rng = random.Random(cfg.seed)
        faults = Faults(cfg.loss, cfg.duplicate, cfg.reorder, cfg.delay_ms / 1000.0)
        self._in = FaultyPipe(faults, rng)
        self._out = FaultyPipe(faults, rng)
        self._lock = threading.RLock()  # guards state shared with in-process callers
        lat, lon, alt = cfg.home
        self._plane = LocalPlane(lat, lon)
        self.nav = NavSettings(profile=cfg.profile, airspeed=cfg.airspeed_mps, wp_radius=cfg.wp_radius_m,
                               loiter_radius=cfg.loiter_radius_m, min_turn_radius=cfg.turn_radius_m,
                               roll_tau_s=cfg.roll_tau_s, roll_rate_dps=cfg.roll_rate_dps, turn_gain=cfg.turn_gain,
                               wind_speed=cfg.wind_mps, wind_from_deg=cfg.wind_from_deg % 360.0,
                               l1=L1Params(period_s=cfg.l1_period_s, lim_bank_deg=cfg.lim_bank_deg))
        start = aircraft.AircraftState(0.0, 0.0, alt + cfg.start_alt_m, maths_rad(cfg.heading_deg),
                                       cfg.airspeed_mps)
        self.autopilot = Autopilot(self._plane, cfg.home, start, self.nav)
        self.traffic = None if cfg.target is None else Traffic(cfg.target, self._plane, random.Random(rng.random()))
        self.server = MissionServer(cfg.profile, lambda: self.config.home, self._on_commit, self._text_info,
                                    cfg.request_resend_s, cfg.upload_timeout_s)
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._last_addr: tuple | None = None
        self._peer_addrs: set[tuple] = set()
        self._outbox: list[tuple[bytes, tuple]] = []
        self._boot_wall = time.monotonic()
        self._next_hb = 0.0
        self._sim_debt = 0.0
        # Streamed messages: id -> simulated-time rate (Hz; 0 = not streamed), and when each is next due.
        self._rates = {C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: cfg.position_rate_hz,
                       C.MAVLINK_MSG_ID_VFR_HUD: cfg.air_data_rate_hz, C.MAVLINK_MSG_ID_WIND: cfg.air_data_rate_hz,
                       C.MAVLINK_MSG_ID_HOME_POSITION: 0.0}
        if not cfg.wind_message:
            del self._rates[C.MAVLINK_MSG_ID_WIND]  # not streamed, and refused when asked for
        self._default_rates = dict(self._rates)
        self._next_due = dict.fromkeys(self._rates, 0.0)

    # -- lifecycle ----------------------------------------------------------------------

    @property
    def port(self) -> int:
        if self._sock is None:
            raise RuntimeError("vehicle not started")
        return self._sock.getsockname()[1]

    @property
    def url(self) -> str:
        return f"udpin:{self._endpoint.host}:{self.port}"

    @property
    def out_urls(self) -> list[str]:
        return [f"udpout:{host}:{port}" for host, port in self._out_addrs]

    def bind(self) -> None:
        if self._sock is None:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind((self._endpoint.host, self._endpoint.port))
            sock.setblocking(False)
            self._sock = sock
            for ep in self._out_endpoints:
                addr = (socket.gethostbyname(ep.host), ep.port)  # replies come from the numeric address
                out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                out.setblocking(False)  # bound to a free port by the first sendto
                self._out_addrs.append(addr)
                self._out_socks.append(out)
                self._via[addr] = out

    def start(self) -> "MockVehicle":
        self.bind()
        self._stop.clear()
        self._thread = threading.Thread(target=self.run, name="sitl-mock", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._sock is not None:
            for sock in (self._sock, *self._out_socks):
                sock.close()
            self._sock = None
            self._out_socks.clear()
            self._out_addrs.clear()
            self._via.clear()

    def __enter__(self) -> "MockVehicle":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def restart(self) -> None:
        """Reboot: transfers in progress are dropped, stored mission and fence are kept."""
        with self._lock:
            self.server.restart()
            self.autopilot.reset()
            if self.traffic is not None:  # traffic times are from boot
                self.traffic = Traffic(self.config.target, self._plane, self.traffic.rng)
            self._sim_debt = 0.0
            self._next_due = dict.fromkeys(self._rates, 0.0)

    # -- in-process inspection (tests) --------------------------------------------------

    @property
    def sim_time(self) -> float:
        return self.autopilot.t

    def set_wind(self, speed_mps: float, from_deg: float) -> None:
        """Change the wind now (as PARAM_SET of SIM_WIND_SPD and SIM_WIND_DIR); ValueError if unusable."""
        trial = replace(self.nav)
        if not (params.set_value(trial, "SIM_WIND_SPD", speed_mps) and params.set_value(trial, "SIM_WIND_DIR", from_deg)):
            raise ValueError(f"wind {speed_mps:g} m/s from {from_deg:g}: speed must be 0..100 m/s and "
                             "the direction -360..360 degrees")
        with self._lock:
            self.nav.wind_speed, self.nav.wind_from_deg = trial.wind_speed, trial.wind_from_deg

    def mission(self, mission_type: int = MISSION) -> list:
        with self._lock:
            return [self.server.item(mission_type, i) for i in range(self.server.count(mission_type))]

    @property
    def peers(self) -> frozenset[tuple]:
        """Every (host, port) a datagram has come from since the vehicle started."""
        with self._lock:
            return frozenset(self._peer_addrs)

    @property
    def dropped(self) -> int:
        """Datagrams the fault injection has dropped, both ways."""
        return self._in.dropped + self._out.dropped

    @property
    def mode_name(self) -> str:
        return "INITIALISING" if self._initialising else MODE_NAMES[self.autopilot.mode]

    # -- main loop ----------------------------------------------------------------------

    def run(self) -> None:
        self.bind()
        cfg = self.config
        self._sim_debt = 0.0
        last = time.monotonic()
        while not self._stop.is_set():
            readable, _, _ = select.select([self._sock, *self._out_socks], [], [], 0.005)
            now = time.monotonic()
            for sock in readable:
                self._read(sock, now)
            with self._lock:
                for data, addr, sock in self._in.due(now):
                    self._receive(data, addr, sock, now)
                self._advance_sim((now - last) * cfg.speedup, now)
                self._send_many(self.server.tick(now))
                self._telemetry(now)
            last = now
            self._flush(now)

    def _read(self, sock: socket.socket, now: float) -> None:
        while True:
            try:
                data, addr = sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. ICMP port unreachable reported on a UDP socket
            self._in.push((data, addr, sock), now)

    def _flush(self, now: float) -> None:
        with self._lock:
            pending, self._outbox = self._outbox, []
        for data, addr in pending:
            self._out.push((data, addr), now)
        for data, addr in self._out.due(now):
            try:
                self._via.get(addr, self._sock).sendto(data, addr)
            except OSError:
                pass  # the client went away; UDP has no one to tell

    def _advance_sim(self, sim_seconds: float, now: float) -> None:
        cfg = self.config
        # Never owe more than 0.25 s of wall time: a slow host slows the simulation
        # instead of making it jump.
        self._sim_debt = min(self._sim_debt + sim_seconds, 0.25 * cfg.speedup + cfg.sim_step_s)
        deadline = now + 0.02
        while self._sim_debt >= cfg.sim_step_s:
            self._sim_debt -= cfg.sim_step_s
            self.autopilot.step(cfg.sim_step_s)
            self._sim_events()
            if self.traffic is not None:
                ap = self.autopilot
                for msg in self.traffic.step(cfg.sim_step_s, ap.state.pos if ap.armed else None):
                    self._broadcast(msg)
            self._streams()
            if time.monotonic() > deadline:
                break  # keep answering the socket
        self.server.refuse_uploads = self._initialising

    @property
    def _initialising(self) -> bool:
        return self.autopilot.t < self.config.boot_delay_s

    def _streams(self) -> None:
        """Streamed messages, evenly spaced in simulated time at their rate or as often as
        max_wall_rate_hz of wall time allows, whichever is sparser."""
        cfg, t = self.config, self.autopilot.t
        for msg_id, rate in self._rates.items():
            if rate > 0 and t >= self._next_due[msg_id]:
                self._next_due[msg_id] = t + max(1.0 / rate, cfg.speedup / cfg.max_wall_rate_hz)
                self._broadcast(self._stream_msg(msg_id))

    def _stream_msg(self, msg_id: int):
        ap = self.autopilot
        if msg_id == C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            return self._position_msg()
        if msg_id == C.MAVLINK_MSG_ID_VFR_HUD:
            return telemetry.vfr_hud(ap)
        if msg_id == C.MAVLINK_MSG_ID_WIND:
            return telemetry.wind(ap)
        return telemetry.home_position(ap)

    def _message_interval(self, msg_id: int, interval_us: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 stops a stream, 0 restores its default rate."""
        if msg_id not in self._rates:
            return False
        if interval_us < 0:
            self._rates[msg_id] = 0.0
        elif interval_us == 0:
            self._rates[msg_id] = self._default_rates[msg_id]
        else:
            self._rates[msg_id] = 1e6 / interval_us
        self._next_due[msg_id] = self.autopilot.t
        return True

    # -- messages in ----------------------------------------------------------------------

    def _receive(self, data: bytes, addr: tuple, sock: socket.socket, now: float) -> None:
        if sock is self._sock:
            self._last_addr = addr  # --out addresses get telemetry anyway
        self._via[addr] = sock
        self._peer_addrs.add(addr)
        for msg in self._codec.decode(data):
            peer = Peer(msg.get_srcSystem(), msg.get_srcComponent(), addr)
            kind = msg.get_type()
            if kind.startswith("MISSION_") and kind not in ("MISSION_SET_CURRENT", "MISSION_ACK"):
                self._send_many(self.server.handle(msg, peer, now))
            elif kind in ("COMMAND_LONG", "COMMAND_INT"):
                self._command(msg, peer)
            elif kind == "SET_MODE":
                if msg.target_system in (0, 1):
                    self._set_mode(msg.custom_mode)
            elif kind == "MISSION_SET_CURRENT":
                if self.autopilot.set_current(msg.seq, reset_origin=True):
                    self._sim_events()
            elif kind.startswith("PARAM_"):
                self._param(msg, peer)

    def _command(self, msg, peer: Peer) -> None:
        if msg.target_system not in (0, 1):
            return
        cmd = msg.command
        ap = self.autopilot
        result = C.MAV_RESULT_ACCEPTED
        if not all(math.isfinite(v) for v in _command_floats(msg)):
            # Every command the mock serves takes finite numbers; NaN or inf would reach
            # int() or the flight model. Refused before anything is looked at.
            result = C.MAV_RESULT_DENIED
        elif cmd == C.MAV_CMD_COMPONENT_ARM_DISARM:
            if self._initialising and msg.param1 == 1:
                result = C.MAV_RESULT_TEMPORARILY_REJECTED
            else:
                ap.arm(msg.param1 == 1)
        elif cmd == C.MAV_CMD_DO_SET_MODE:
            if not self._set_mode(int(msg.param2)):
                result = C.MAV_RESULT_FAILED
        elif cmd == C.MAV_CMD_MISSION_START:
            if self._initialising:
                result = C.MAV_RESULT_TEMPORARILY_REJECTED
            else:
                ap.start_mission(int(msg.param1) if msg.param1 >= 1 else 1)
        elif cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            if not ap.change_speed(int(msg.param1), msg.param2):
                result = C.MAV_RESULT_DENIED
        elif cmd == C.MAV_CMD_DO_SET_MISSION_CURRENT:
            if not ap.set_current(int(msg.param1)):
                result = C.MAV_RESULT_DENIED
        elif cmd == C.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN and msg.param1 == 1:
            self._reply(C.MAVLink_command_ack_message(cmd, result, 0, 0, peer.sysid, peer.compid), peer)
            self.restart()
            return
        elif cmd == C.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not self._message_interval(int(msg.param1), msg.param2):
                result = C.MAV_RESULT_UNSUPPORTED
        elif cmd == C.MAV_CMD_REQUEST_MESSAGE:
            if int(msg.param1) in self._rates:
                self._reply(self._stream_msg(int(msg.param1)), peer)
            else:
                result = C.MAV_RESULT_UNSUPPORTED
        else:
            result = C.MAV_RESULT_UNSUPPORTED
        self._reply(C.MAVLink_command_ack_message(cmd, result, 0, 0, peer.sysid, peer.compid), peer)
        self._sim_events()

    def _set_mode(self, custom_mode: int) -> bool:
        if self._initialising:
            return False
        return self.autopilot.set_mode(custom_mode)

    def _param(self, msg, peer: Peer) -> None:
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            for name in params.NAMES:
                self._reply(self._param_msg(name), peer)
            return
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else ""
        if kind == "PARAM_REQUEST_READ":
            if 0 <= msg.param_index < len(params.NAMES):
                name = params.NAMES[msg.param_index]
            if name in params.TABLE:
                self._reply(self._param_msg(name), peer)
        elif kind == "PARAM_SET" and name in params.TABLE:
            if not math.isfinite(msg.param_value):
                return  # ArduPilot (GCS_MAVLINK::handle_param_set) ignores it: no change, no reply
            if params.set_value(self.nav, name, msg.param_value) and name == "AIRSPEED_CRUISE":
                self.autopilot.airspeed = self.nav.airspeed
            self._broadcast(self._param_msg(name))

    def _param_msg(self, name: str):
        return C.MAVLink_param_value_message(name.encode(), params.get(self.nav, name),
                                             C.MAV_PARAM_TYPE_REAL32, len(params.NAMES),
                                             params.NAMES.index(name))

    def _on_commit(self, mission_type: int, items: list) -> None:
        if mission_type == MISSION:
            self.autopilot.set_mission(items)
            self._sim_events()
        elif mission_type == FENCE:
            self.autopilot.set_fence(items)

    def _text_info(self, text: str) -> None:
        self._broadcast(C.MAVLink_statustext_message(C.MAV_SEVERITY_INFO, text.encode()[:50], 0, 0))

    # -- messages out -----------------------------------------------------------------------

    def _sim_events(self) -> None:
        ap = self.autopilot
        events, ap.events = ap.events, []
        for ev in events:
            if ev[0] == "reached":
                # A position report first, so a client stopping at this message has
                # the position where the item was reached.
                self._broadcast(self._position_msg())
                self._broadcast(C.MAVLink_mission_item_reached_message(ev[1]))
            elif ev[0] == "text":
                self._broadcast(C.MAVLink_statustext_message(ev[1], ev[2].encode()[:50], 0, 0))
            elif ev[0] == "current":
                self._broadcast(self._mission_current_msg())

    def _telemetry(self, now: float) -> None:
        if now < self._next_hb:
            return
        self._next_hb = now + 1.0  # 1 Hz of wall time, whatever the speed-up
        ap = self.autopilot
        self._broadcast(telemetry.heartbeat(ap, self._initialising))
        self._broadcast(telemetry.sys_status(ap))
        self._broadcast(self._mission_current_msg())
        if ap.fence:
            self._broadcast(telemetry.fence_status(ap))

    def _mission_current_msg(self):
        return telemetry.mission_current(self.autopilot, self.server.count(MISSION))

    def _position_msg(self):
        return telemetry.position(self.autopilot, self._plane, self.config.home[2])

    def _broadcast(self, msg) -> None:
        dests = list(self._out_addrs)
        if self._last_addr is not None and self._last_addr not in dests:
            dests.append(self._last_addr)
        if dests:
            data = self._codec.encode(msg)  # one sequence number for every destination
            self._outbox.extend((data, addr) for addr in dests)

    def _reply(self, msg, peer: Peer) -> None:
        self._outbox.append((self._codec.encode(msg), peer.addr))

    def _send_many(self, replies) -> None:
        for msg, peer in replies:
            self._reply(msg, peer)


def _command_floats(msg) -> tuple[float, ...]:
    """The float fields of a COMMAND_LONG (param1-7) or COMMAND_INT (param1-4, z)."""
    if msg.get_type() == "COMMAND_INT":
        return msg.param1, msg.param2, msg.param3, msg.param4, msg.z
    return msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7
