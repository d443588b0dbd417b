"""Telemetry: what each message from a vehicle changes in its ``VehicleRecord``, including the
alignment of its local NED frame into the world's (from GPS_GLOBAL_ORIGIN, else HOME_POSITION),
and each position's own time (its ``time_boot_ms`` on the link clock, gcs/link/position_time.py).

Handlers raise ``ValueError``/``OverflowError``/``TypeError`` on a well-formed frame with absurd
values; the caller counts and reports those. A LOCAL_POSITION_NED out of range is refused here.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from gcs.frames import GeoPoint, LocalFrameAlignment, ned_to_geodetic
from gcs.link.codec import MAVLinkMessage
from gcs.link.core import LinkCore
from gcs.link.enums import MavModeFlag, MsgId
from gcs.link.events import EventKind
from gcs.link.fleet import TELEMETRY_OK_AFTER_S, PeerLink, VehicleRecord
from px4_contract import FlightMode

__all__ = ["MAX_LOCAL_POS_M", "MAX_SPEED_M_S", "Telemetry"]

# a LOCAL_POSITION_NED beyond these is refused (counted, reported) rather than believed
MAX_LOCAL_POS_M = 1.0e5  # 100 km from the vehicle's own origin
MAX_SPEED_M_S = 100.0

Handler = Callable[[VehicleRecord, MAVLinkMessage, PeerLink, float], None]


class Telemetry:
    """``handler(msgid)``: the function that applies one message to a record, or None."""

    def __init__(self, core: LinkCore, on_ready_change: Callable[[], None]) -> None:
        self._core = core
        self._ready_changed = on_ready_change  # a vehicle may now be heard/aligned enough for a waiter
        self.handlers: dict[int, Handler] = {
            MsgId.HEARTBEAT: self._on_heartbeat,
            MsgId.LOCAL_POSITION_NED: self._on_local_position,
            MsgId.GLOBAL_POSITION_INT: self._on_global_position,
            MsgId.ATTITUDE: self._on_attitude,
            MsgId.SYS_STATUS: self._on_sys_status,
            MsgId.EXTENDED_SYS_STATE: self._on_extended_sys_state,
            MsgId.HOME_POSITION: self._on_home_position,
            MsgId.GPS_GLOBAL_ORIGIN: self._on_gps_global_origin,
            MsgId.STATUSTEXT: self._on_statustext,
        }

    def _on_heartbeat(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        events = self._core.events
        old_mode, old_armed = rec.custom_mode, rec.armed
        rec.custom_mode = int(msg.custom_mode)
        rec.base_mode = int(msg.base_mode)
        rec.system_status = int(msg.system_status)
        rec.mav_type = int(msg.type)
        rec.autopilot = int(msg.autopilot)
        rec.armed = bool(msg.base_mode & MavModeFlag.SAFETY_ARMED)
        rec.last_heartbeat_s = now
        peer.last_heartbeat_s = now
        lost = self._core.lost
        if rec.sysid in lost:
            lost.discard(rec.sysid)
            events.emit(rec.sysid, EventKind.REGAINED)
        if rec.custom_mode != old_mode:
            events.emit(rec.sysid, EventKind.MODE, rec.flight_mode.name if rec.flight_mode else hex(rec.custom_mode))
            if old_mode == FlightMode.OFFBOARD and rec.streaming and now > rec.mode_change_ours_until_s:
                events.emit(rec.sysid, EventKind.OFFBOARD_LOST, rec.flight_mode.name if rec.flight_mode else "")
        if rec.armed != old_armed:
            events.emit(rec.sysid, EventKind.ARMED if rec.armed else EventKind.DISARMED)
        self._ready_changed()

    def _on_local_position(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        x, y, z, vx, vy, vz = msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz
        if not (abs(x) <= MAX_LOCAL_POS_M and abs(y) <= MAX_LOCAL_POS_M and abs(z) <= MAX_LOCAL_POS_M
                and abs(vx) <= MAX_SPEED_M_S and abs(vy) <= MAX_SPEED_M_S and abs(vz) <= MAX_SPEED_M_S):
            # NaN fails every comparison: non-finite and absurd values are refused alike. The last
            # believable position is kept (others still avoid it), the vehicle leaves the swarm until
            # its positions are believable again for TELEMETRY_OK_AFTER_S, and the episode is reported
            rec.bad_messages += 1
            fresh = now - rec.telemetry_bad_s >= TELEMETRY_OK_AFTER_S
            rec.telemetry_bad_s = now
            if fresh:
                self._core.events.emit(rec.sysid, EventKind.STATUSTEXT,
                                       f"bad telemetry refused: LOCAL_POSITION_NED pos ({x:.4g}, {y:.4g}, {z:.4g}) m, "
                                       f"vel ({vx:.4g}, {vy:.4g}, {vz:.4g}) m/s")
            return
        boot_s = msg.time_boot_ms * 1e-3
        if rec.boot_clock.is_stale(boot_s):  # older than the position held (reordered): keep the newer
            rec.stale_positions += 1
            return
        p, v = rec.pos_local_ned, rec.vel_local_ned
        p[0], p[1], p[2] = x, y, z
        v[0], v[1], v[2] = vx, vy, vz
        rec.pos_t_s = rec.boot_clock.to_link(boot_s, now)

    def _on_global_position(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        g = rec.global_deg_m
        g[0], g[1], g[2] = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
        rec.relative_alt_m = msg.relative_alt * 1e-3
        rec.heading_deg = msg.hdg * 0.01 if msg.hdg != 65535 else math.nan

    def _on_attitude(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        a = rec.attitude_rpy_rad
        a[0], a[1], a[2] = msg.roll, msg.pitch, msg.yaw

    def _on_sys_status(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        rec.battery_voltage_v = msg.voltage_battery * 1e-3 if msg.voltage_battery != 65535 else math.nan
        rec.battery_remaining_pct = float(msg.battery_remaining) if msg.battery_remaining >= 0 else math.nan
        rec.errors_comm = int(msg.errors_comm)

    def _on_extended_sys_state(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        rec.landed_state = int(msg.landed_state)

    def _on_home_position(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        rec.home = GeoPoint.from_int(msg.latitude, msg.longitude, msg.altitude)
        rec.home_local_ned = np.array([msg.x, msg.y, msg.z], dtype=float)
        self._core.table.set_home(rec)
        if rec.origin_from != "GPS_GLOBAL_ORIGIN":
            # the origin is where the local frame's zero is: home sits at (x, y, z) in it
            lat, lon, alt = ned_to_geodetic(-rec.home_local_ned, rec.home)
            self._set_origin(rec, GeoPoint(float(lat), float(lon), float(alt)), "HOME_POSITION")

    def _on_gps_global_origin(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        self._set_origin(rec, GeoPoint.from_int(msg.latitude, msg.longitude, msg.altitude), "GPS_GLOBAL_ORIGIN")

    def _set_origin(self, rec: VehicleRecord, origin: GeoPoint, source: str) -> None:
        if rec.origin == origin and rec.origin_from == source:
            return
        core = self._core
        rec.origin = origin
        rec.origin_from = source
        reference = core.reference if core.reference is not None else origin
        if core.reference is None:
            core.reference = origin  # the first vehicle's origin becomes the world's
        rec.alignment = LocalFrameAlignment.between(origin, reference)
        rec.rot_flat = tuple(float(x) for x in rec.alignment.rotation.ravel())
        rec.yaw_offset_rad = rec.alignment.yaw_to_local_rad(0.0)
        core.table.set_alignment(rec)
        off = rec.alignment.offset_ned
        core.events.emit(rec.sysid, EventKind.ALIGNED,
                         f"{source}: origin at N{off[0]:.2f} E{off[1]:.2f} D{off[2]:.2f} m")
        self._ready_changed()

    def _on_statustext(self, rec: VehicleRecord, msg: MAVLinkMessage, peer: PeerLink, now: float) -> None:
        text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
        rec.statustext.append(text)
        self._core.events.emit(rec.sysid, EventKind.STATUSTEXT, text)
