"""Telemetry of one vehicle: stream schedules on simulated time, rate profiles, and one builder
per MAVLink message (vehicle state -> message object, packed by the link's codec).

A builder reads a ``TelemetrySource``: the few things of a vehicle it needs (``World`` for the
shared state, the vehicle's slot, sysid, commander). ``VehicleSurface`` is one; telemetry never
imports the surface that calls it."""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from px4_contract import FlightMode
from vehicles.commander import Commander
from vehicles.mav_enums import (MAV_AUTOPILOT_PX4, MAV_TYPE_QUADROTOR, Capability, MavState, ModeFlag,
                                SensorBit)
from vehicles.world import World

M = mavlink
# default stream rates in Hz (simulated time); PX4's own defaults are higher, ours are chosen to
# keep dozens of vehicles cheap; clients raise them with SET_MESSAGE_INTERVAL
API_RATES_HZ = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0, M.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5, M.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    M.MAVLINK_MSG_ID_ALTITUDE: 1.0, M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 0.2, M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 2.0,
}
GCS_RATES_HZ = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0, M.MAVLINK_MSG_ID_ATTITUDE: 4.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 4.0, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 4.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5, M.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
    M.MAVLINK_MSG_ID_HOME_POSITION: 0.5, M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 0.2,
}
# --telemetry px4: PX4's own defaults for the messages we produce. API link: MAVLINK_MODE_ONBOARD
# in src/modules/mavlink/mavlink_main.cpp (GPS_RAW_INT is "unlimited" there, i.e. at the GPS
# rate: 5 Hz here); GCS link: px4-rc.mavlink raises four streams to 50 Hz on it. The state is
# updated at the outer-loop rate (50 Hz), so a stream never runs faster than that.
API_RATES_PX4_HZ = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0, M.MAVLINK_MSG_ID_ATTITUDE: 100.0,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0, M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 5.0, M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5, M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    M.MAVLINK_MSG_ID_ALTITUDE: 10.0, M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 1.0, M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0, M.MAVLINK_MSG_ID_VFR_HUD: 10.0,
}
GCS_RATES_PX4_HZ = dict(GCS_RATES_HZ)
GCS_RATES_PX4_HZ.update({
    M.MAVLINK_MSG_ID_ATTITUDE: 50.0, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0, M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 50.0,
})
TELEMETRY_PROFILES = {"lean": (API_RATES_HZ, GCS_RATES_HZ), "px4": (API_RATES_PX4_HZ, GCS_RATES_PX4_HZ)}
PX4_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 0xFF     # reports itself as 1.15.0 release
SENSORS = (SensorBit.GYRO | SensorBit.ACCEL | SensorBit.MAG | SensorBit.ABS_PRESSURE | SensorBit.GPS
           | SensorBit.ANGULAR_RATE_CONTROL | SensorBit.ATTITUDE_STABILIZATION | SensorBit.YAW_POSITION
           | SensorBit.Z_ALTITUDE_CONTROL | SensorBit.XY_POSITION_CONTROL | SensorBit.MOTOR_OUTPUTS
           | SensorBit.AHRS | SensorBit.BATTERY | SensorBit.PREARM_CHECK)


class TelemetrySource(Protocol):
    """What the builders read of one vehicle."""

    world: World
    slot: int
    sysid: int
    commander: Commander
    position_target: tuple | None     # (frame, type_mask, OffboardSetpoint) of the last setpoint

    @property
    def t(self) -> float: ...

    def home_alt_amsl(self) -> float: ...


class Streams:
    """Per-link telemetry schedule on simulated time."""

    def __init__(self, rates_hz: dict[int, float], phase_s: float) -> None:
        self.interval = {mid: 1.0 / hz for mid, hz in rates_hz.items()}
        self.defaults = dict(self.interval)
        self.next_due = {mid: phase_s for mid in self.interval}
        self.earliest = phase_s

    def set_interval(self, msg_id: int, interval_us: float, t: float) -> None:
        if interval_us < 0:
            self.interval.pop(msg_id, None)
            self.next_due.pop(msg_id, None)
        else:
            if interval_us == 0:
                if msg_id not in self.defaults:
                    self.interval.pop(msg_id, None)
                    self.next_due.pop(msg_id, None)
                    return
                value = self.defaults[msg_id]
            else:
                value = interval_us * 1e-6
            self.interval[msg_id] = value
            self.next_due[msg_id] = t
        self.earliest = min(self.next_due.values(), default=math.inf)

    def due(self, t: float) -> list[int]:
        if t < self.earliest:
            return []
        out = []
        for mid, when in self.next_due.items():
            if when <= t:
                out.append(mid)
                step = self.interval[mid]
                self.next_due[mid] = when + step if t - when < step else t + step
        self.earliest = min(self.next_due.values(), default=math.inf)
        return out


# ---- message builders (one per telemetry message) ----------------------------------------
def _heartbeat(v: TelemetrySource):
    c = v.commander
    base = ModeFlag.CUSTOM_MODE_ENABLED
    if c.armed:
        base |= ModeFlag.SAFETY_ARMED
    if c.mode in (FlightMode.AUTO_LOITER, FlightMode.AUTO_TAKEOFF, FlightMode.AUTO_LAND, FlightMode.AUTO_RTL,
                  FlightMode.AUTO_MISSION):
        base |= ModeFlag.AUTO_ENABLED | ModeFlag.GUIDED_ENABLED | ModeFlag.STABILIZE_ENABLED
    elif c.mode == FlightMode.OFFBOARD:
        base |= ModeFlag.GUIDED_ENABLED | ModeFlag.STABILIZE_ENABLED
    if c.terminated:
        status = MavState.FLIGHT_TERMINATION
    elif c.armed:
        status = MavState.ACTIVE
    else:
        status = MavState.STANDBY
    return M.MAVLink_heartbeat_message(MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, int(base), int(c.mode), int(status), 3)


def _attitude(v: TelemetrySource):
    s = v.world.state
    a, r = s.att_rad[v.slot], s.rates_rad_s[v.slot]
    return M.MAVLink_attitude_message(v.world.boot_ms(), a[0], a[1], a[2], r[0], r[1], r[2])


def _local_position(v: TelemetrySource):
    s = v.world.state
    p, vel = s.pos_ned[v.slot], s.vel_ned[v.slot]
    return M.MAVLink_local_position_ned_message(v.world.boot_ms(), p[0], p[1], p[2], vel[0], vel[1], vel[2])


def _global_position(v: TelemetrySource):
    s, i = v.world.state, v.slot
    vel = s.vel_ned[i]
    hdg = int(math.degrees(s.att_rad[i, 2]) % 360.0 * 100)
    rel = s.alt_amsl_m[i] - v.home_alt_amsl()
    return M.MAVLink_global_position_int_message(
        v.world.boot_ms(), int(s.lat_deg[i] * 1e7), int(s.lon_deg[i] * 1e7), int(s.alt_amsl_m[i] * 1000),
        int(rel * 1000), _i16(vel[0] * 100), _i16(vel[1] * 100), _i16(vel[2] * 100), hdg)


def _i16(x: float) -> int:
    return int(max(-32767, min(32767, x)))


def _sys_status(v: TelemetrySource):
    b = v.world.battery
    i = v.slot
    return M.MAVLink_sys_status_message(
        int(SENSORS), int(SENSORS), int(SENSORS), 200, int(b.voltage_v[i] * 1000), int(b.current_a[i] * 100),
        int(b.soc[i] * 100), 0, min(65535, v.world.counters[i].total()),
        min(65535, v.world.counters[i].socket_errors), 0, 0, 0)  # errors_count1: socket errors


def _extended_sys_state(v: TelemetrySource):
    return M.MAVLink_extended_sys_state_message(0, int(v.commander.landed_state))


def _battery_status(v: TelemetrySource):
    b, i = v.world.battery, v.slot
    cells = [int(b.voltage_v[i] / b.cells * 1000)] * b.cells + [65535] * (10 - b.cells)
    return M.MAVLink_battery_status_message(
        0, 1, 1, 2500, cells, int(b.current_a[i] * 100), int(b.consumed_mah[i]), -1, int(b.soc[i] * 100))


def _gps_raw(v: TelemetrySource):
    s, i = v.world.state, v.slot
    vel = s.vel_ned[i]
    ground = math.hypot(vel[0], vel[1])
    cog = int(math.degrees(math.atan2(vel[1], vel[0])) % 360 * 100) if ground > 0.2 else 65535
    return M.MAVLink_gps_raw_int_message(
        int(v.t * 1e6), 3, int(s.lat_deg[i] * 1e7), int(s.lon_deg[i] * 1e7), int(s.alt_amsl_m[i] * 1000),
        80, 120, int(ground * 100), cog, 12)


def _altitude(v: TelemetrySource):
    s, i = v.world.state, v.slot
    amsl = float(s.alt_amsl_m[i])
    return M.MAVLink_altitude_message(int(v.t * 1e6), amsl, amsl, float(-s.pos_ned[i, 2]),
                                      amsl - v.home_alt_amsl(), float(s.agl_m[i]), float(s.agl_m[i]))


def _home_position(v: TelemetrySource):
    i, c = v.slot, v.commander
    h = c.home_ned
    lat, lon, alt = v.world.ned_to_geodetic(i, h)
    return M.MAVLink_home_position_message(int(lat * 1e7), int(lon * 1e7), int(alt * 1000), h[0], h[1], h[2],
                                           [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(v.t * 1e6))


def _gps_origin(v: TelemetrySource):
    s, i = v.world.state, v.slot
    return M.MAVLink_gps_global_origin_message(int(s.origin_lat_deg[i] * 1e7), int(s.origin_lon_deg[i] * 1e7),
                                               int(s.origin_alt_m[i] * 1000), int(v.t * 1e6))


def _autopilot_version(v: TelemetrySource):
    caps = (Capability.MISSION_FLOAT | Capability.PARAM_FLOAT | Capability.MISSION_INT | Capability.COMMAND_INT
            | Capability.PARAM_ENCODE_BYTEWISE | Capability.SET_ATTITUDE_TARGET | Capability.SET_POSITION_TARGET_LOCAL_NED
            | Capability.MAVLINK2
            | Capability.MISSION_FENCE | Capability.MISSION_RALLY)
    return M.MAVLink_autopilot_version_message(
        int(caps), PX4_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x5357, 0x4743, 0x5357000000 + v.sysid)


def _position_target(v: TelemetrySource):
    t = v.world.boot_ms()
    pt = v.position_target
    if pt is None:
        p = v.commander.hold_ned
        return M.MAVLink_position_target_local_ned_message(t, 1, 0xDF8, p[0], p[1], p[2], 0, 0, 0, 0, 0, 0,
                                                           v.commander.hold_yaw, 0)
    frame, mask, sp = pt
    pos = np.nan_to_num(sp.pos_ned)
    vel = np.nan_to_num(sp.vel_ned)
    return M.MAVLink_position_target_local_ned_message(
        t, 1, mask, pos[0], pos[1], pos[2], vel[0], vel[1], vel[2], 0, 0, 0,
        0.0 if math.isnan(sp.yaw_rad) else sp.yaw_rad, 0.0 if math.isnan(sp.yawrate_rad_s) else sp.yawrate_rad_s)


def _attitude_quaternion(v: TelemetrySource):
    s = v.world.state
    (roll, pitch, yaw), r = s.att_rad[v.slot], s.rates_rad_s[v.slot]
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
         cr * cp * sy - sr * sp * cy)
    return M.MAVLink_attitude_quaternion_message(v.world.boot_ms(), *q, r[0], r[1], r[2], [0.0] * 4)


def _vfr_hud(v: TelemetrySource):
    s, i = v.world.state, v.slot
    vel = s.vel_ned[i]
    ground = math.hypot(vel[0], vel[1])
    hdg = int(math.degrees(s.att_rad[i, 2]) % 360.0)
    return M.MAVLink_vfr_hud_message(ground, ground, hdg, int(min(100, max(0, s.thrust[i] * 100))),
                                     float(s.alt_amsl_m[i]), float(-vel[2]))


BUILDERS = {
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _attitude_quaternion,
    M.MAVLINK_MSG_ID_VFR_HUD: _vfr_hud,
    M.MAVLINK_MSG_ID_HEARTBEAT: _heartbeat,
    M.MAVLINK_MSG_ID_ATTITUDE: _attitude,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _local_position,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _global_position,
    M.MAVLINK_MSG_ID_SYS_STATUS: _sys_status,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _extended_sys_state,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: _battery_status,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: _gps_raw,
    M.MAVLINK_MSG_ID_ALTITUDE: _altitude,
    M.MAVLINK_MSG_ID_HOME_POSITION: _home_position,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: _gps_origin,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: _autopilot_version,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: _position_target,
}
