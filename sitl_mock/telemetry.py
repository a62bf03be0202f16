"""The vehicle's periodic and event messages, built from the autopilot state."""
from __future__ import annotations

import math

from .autopilot import MODES, Autopilot
from .geo import LocalPlane, compass_deg
from .wire import mavlink as C

SENSORS = (C.MAV_SYS_STATUS_SENSOR_3D_GYRO | C.MAV_SYS_STATUS_SENSOR_3D_ACCEL | C.MAV_SYS_STATUS_SENSOR_GPS
           | C.MAV_SYS_STATUS_AHRS)
GUIDED_MODES = (MODES["AUTO"], MODES["RTL"], MODES["LOITER"], MODES["GUIDED"])


def heartbeat(ap: Autopilot, initialising: bool):
    if initialising:
        custom, status = MODES["INITIALISING"], C.MAV_STATE_BOOT
    else:
        custom, status = ap.mode, C.MAV_STATE_ACTIVE if ap.armed else C.MAV_STATE_STANDBY
    base = C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if ap.armed:
        base |= C.MAV_MODE_FLAG_SAFETY_ARMED
    if custom in GUIDED_MODES:
        base |= C.MAV_MODE_FLAG_AUTO_ENABLED | C.MAV_MODE_FLAG_GUIDED_ENABLED | C.MAV_MODE_FLAG_STABILIZE_ENABLED
    return C.MAVLink_heartbeat_message(C.MAV_TYPE_FIXED_WING, C.MAV_AUTOPILOT_ARDUPILOTMEGA, base, custom, status, 3)


def sys_status(ap: Autopilot):
    # MAVProxy and QGC read fence presence/breach from the GEOFENCE bits.
    present = SENSORS | C.MAV_SYS_STATUS_GEOFENCE
    enabled = SENSORS | (C.MAV_SYS_STATUS_GEOFENCE if ap.fence else 0)
    health = present & ~(C.MAV_SYS_STATUS_GEOFENCE if ap.breached else 0)
    return C.MAVLink_sys_status_message(present, enabled, health, 0, 12600, -1, -1, 0, 0, 0, 0, 0, 0)


def fence_status(ap: Autopilot):
    return C.MAVLink_fence_status_message(int(ap.breached), ap.breach_count,
                                          C.FENCE_BREACH_BOUNDARY if ap.breached else 0,
                                          _ms(ap.t), 0)


def mission_current(ap: Autopilot, total: int):
    if not ap.items:
        state = C.MISSION_STATE_NO_MISSION
    elif ap.running and ap.mode == MODES["AUTO"]:
        state = C.MISSION_STATE_ACTIVE
    elif ap.completed:
        state = C.MISSION_STATE_COMPLETE
    else:
        state = C.MISSION_STATE_NOT_STARTED
    return C.MAVLink_mission_current_message(ap.current_seq, total, state, 0)


def position(ap: Autopilot, plane: LocalPlane, home_alt: float):
    s = ap.state
    lat, lon = plane.to_latlon(s.e, s.n)
    ve, vn = s.vel
    return C.MAVLink_global_position_int_message(
        _ms(ap.t), int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(s.alt * 1000)),
        int(round((s.alt - home_alt) * 1000)), int(round(vn * 100)), int(round(ve * 100)),
        int(round(-s.climb * 100)), int(round(compass_deg(s.psi) * 100)) % 36000)


def _ms(t: float) -> int:
    return int(t * 1000) & 0xFFFFFFFF


def vfr_hud(ap: Autopilot):
    """VFR_HUD as ArduPlane fills it: airspeed is the EAS estimate, alt AMSL (GCS_Common.cpp send_vfr_hud)."""
    s = ap.state
    return C.MAVLink_vfr_hud_message(ap.eas, s.ground_speed, int(round(compass_deg(s.psi))) % 360,
                                     50 if ap.armed else 0, s.alt, s.climb)


def wind(ap: Autopilot):
    """WIND (ardupilotmega 168): direction the wind comes from (degrees), speed, vertical speed.

    As GCS_Common.cpp send_wind fills it from the NED wind vector (where it blows towards):
    direction degrees(atan2(-wind.y, -wind.x)), in (-180, 180] (from the west is -90; calm
    is -180, the angle of a zero vector), speed its length. The mock reports the true wind
    (ArduPlane reports its EKF's estimate, which converges within a few turns).
    """
    s = ap.state
    we, wn, wd = s.wind_e, s.wind_n, 0.0
    return C.MAVLink_wind_message(math.degrees(math.atan2(-we, -wn)), math.hypot(we, wn), wd)


def home_position(ap: Autopilot):
    lat, lon, alt = ap.home
    return C.MAVLink_home_position_message(int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
                                           0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                                           int(ap.t * 1e6))
