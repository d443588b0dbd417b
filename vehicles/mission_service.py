"""The mission protocol on one vehicle's links: MAVLink messages in and out of ``MissionServer``,
accepted plans into the commander (fence geometry, mission legs), mission commands (MISSION_START,
DO_SET_MISSION_CURRENT, DO_ORBIT), and the progress messages (MISSION_CURRENT at 1 Hz and on
change, MISSION_ITEM_REACHED on every item reached).

The surface owns one ``MissionService`` and calls ``handle`` for the mission message ids,
``command`` for the mission commands and ``send_due`` once per step.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from px4_contract.mavlink_enums import MavCmd, MavMissionResult, MavMissionType, MavResult
import numpy as np

import vehicles.geofence as geofence
from vehicles.mission_exec import GLOBAL_FRAMES, GLOBAL_RELATIVE_FRAMES, check_global, check_mission_item, legs_from_items, make_orbit
from vehicles.mission_exec import ORBIT_DEFAULT_SPEED_M_S, ORBIT_RADIUS_MIN_M, MissionRun
from vehicles.mission_protocol import (MissionItem, MissionServer, OutAck, OutCount, OutItem, OutRequest, OutText,
                                       PlanChanged)

if TYPE_CHECKING:
    from vehicles.link import MavLink
    from vehicles.commander import Commander
    from vehicles.world import World

M = mavlink
MISSION_MSG_IDS = frozenset({
    M.MAVLINK_MSG_ID_MISSION_COUNT, M.MAVLINK_MSG_ID_MISSION_ITEM_INT, M.MAVLINK_MSG_ID_MISSION_ITEM,
    M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST, M.MAVLINK_MSG_ID_MISSION_REQUEST_INT, M.MAVLINK_MSG_ID_MISSION_REQUEST,
    M.MAVLINK_MSG_ID_MISSION_ACK, M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL, M.MAVLINK_MSG_ID_MISSION_SET_CURRENT,
})
MISSION_COMMANDS = frozenset({MavCmd.MISSION_START, MavCmd.DO_SET_MISSION_CURRENT, MavCmd.DO_ORBIT})
MISSION_CURRENT_PERIOD_S = 1.0
MISSION_COMPONENTS = (0, 1, 190)  # ALL, AUTOPILOT1, MISSIONPLANNER (PX4 answers all three)
# MISSION_STATE (MAVLink common)
STATE_NO_MISSION, STATE_NOT_STARTED, STATE_ACTIVE, STATE_PAUSED, STATE_COMPLETE = 1, 2, 3, 4, 5


def check_item(item: MissionItem) -> MavMissionResult:
    mtype = item.mission_type
    if mtype == MavMissionType.MISSION:
        return check_mission_item(item)
    if mtype == MavMissionType.FENCE:
        if item.command not in geofence.FENCE_COMMANDS:
            return MavMissionResult.UNSUPPORTED
        result = check_global(item)
        return result if result != MavMissionResult.ACCEPTED else geofence.check_item(item.command, item.param1)
    if mtype == MavMissionType.RALLY:
        if item.command != MavCmd.NAV_RALLY_POINT:
            return MavMissionResult.UNSUPPORTED
        return check_global(item)
    return MavMissionResult.UNSUPPORTED


def _vertices(items) -> list[geofence.FenceVertex]:
    return [geofence.FenceVertex(it.command, it.param1, it.x * 1e-7, it.y * 1e-7) for it in items]


def check_plan(mission_type: MavMissionType, items) -> MavMissionResult:
    if mission_type == MavMissionType.FENCE:
        return geofence.check_plan(_vertices(items))
    return MavMissionResult.ACCEPTED


class MissionHost(Protocol):
    """What the service needs of the vehicle it serves (``vehicles.surface.VehicleSurface``
    provides it; a Protocol, so the surface and this module do not import each other)."""

    slot: int
    sysid: int
    commander: Commander
    world: World  # the simulation's state, counters and geodetic helpers

    @property
    def t(self) -> float: ...
    def pos(self) -> Any: ...
    def yaw(self) -> float: ...
    def links(self) -> list[MavLink]: ...
    def home_alt_amsl(self) -> float: ...


class MissionService:
    def __init__(self, surface: MissionHost) -> None:
        self.v = surface
        self.server = MissionServer(check_item, check_plan)
        self._link: MavLink | None = None  # the link of the transfer in progress
        self._next_current_s = 0.0
        self._last_current: tuple[int, int] | None = None

    # ---------------------------------------------------------------- incoming
    def handle(self, link: MavLink, msg) -> None:
        if msg.target_system not in (0, self.v.sysid) or msg.target_component not in MISSION_COMPONENTS:
            self.v.world.counters[self.v.slot].not_for_us += 1
            return
        mid = msg.get_msgId()
        t = self.v.t
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = getattr(msg, "mission_type", 0)
        s = self.server
        if mid == M.MAVLINK_MSG_ID_MISSION_COUNT:
            out = s.on_count(partner, int(msg.count), mtype, t)
        elif mid in (M.MAVLINK_MSG_ID_MISSION_ITEM_INT, M.MAVLINK_MSG_ID_MISSION_ITEM):
            out = s.on_item(partner, _item_from(msg), t)
        elif mid == M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST:
            out = s.on_request_list(partner, mtype, t)
        elif mid in (M.MAVLINK_MSG_ID_MISSION_REQUEST_INT, M.MAVLINK_MSG_ID_MISSION_REQUEST):
            out = s.on_request(partner, int(msg.seq), mtype, t)
        elif mid == M.MAVLINK_MSG_ID_MISSION_ACK:
            out = s.on_ack(partner, mtype)
        elif mid == M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL:
            out = s.on_clear_all(partner, mtype)
        else:  # MISSION_SET_CURRENT
            self.set_current(int(msg.seq))
            return
        self._link = link
        self._emit(link, out)

    def command(self, command: int, p: list[float]) -> MavResult:
        c, v = self.v.commander, self.v
        pos, yaw = v.pos().copy(), v.yaw()
        if command == MavCmd.MISSION_START:
            first = int(p[0]) if math.isfinite(p[0]) and p[0] >= 0 else 0
            return c.start_mission(first, pos, yaw)
        if command == MavCmd.DO_SET_MISSION_CURRENT:
            if not math.isfinite(p[0]) or p[0] < 0:
                return MavResult.DENIED
            return MavResult.ACCEPTED if self.set_current(int(p[0])) else MavResult.DENIED
        # DO_ORBIT: param1 radius (m, sign = direction), param2 speed (m/s), param3 yaw behaviour,
        # 5/6 centre lat/lon (deg), 7 altitude AMSL (m); NaN: current orbit's value, or here
        old = c.orbit
        radius = p[0] if math.isfinite(p[0]) and p[0] != 0 else (old.radius_m if old else ORBIT_RADIUS_MIN_M)
        speed = p[1] if math.isfinite(p[1]) else (old.speed_m_s if old else ORBIT_DEFAULT_SPEED_M_S)
        yaw_mode = int(p[2]) if math.isfinite(p[2]) else 0
        lat, lon, alt = p[4], p[5], p[6]
        if math.isfinite(lat) and math.isfinite(lon) and (lat, lon) != (0.0, 0.0):
            if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                return MavResult.DENIED
            center = tuple(v.world.geodetic_to_ned(v.slot, lat, lon, 0.0)[:2])
        else:
            center = old.center_ne if old else (float(pos[0]), float(pos[1]))
        down = float(v.world.geodetic_to_ned(v.slot, math.nan, math.nan, alt)[2]) if math.isfinite(alt) else (
            old.down_m if old else float(pos[2]))
        if max(abs(center[0] - pos[0]), abs(center[1] - pos[1]), abs(down - pos[2])) > 1.0e4:
            return MavResult.DENIED
        return c.start_orbit(make_orbit(center, down, radius, speed, yaw_mode, yaw), pos, yaw)

    def set_current(self, seq: int) -> bool:
        plan = self.server.plans[MavMissionType.MISSION]
        if not 0 <= seq < len(plan):
            self._broadcast(M.MAVLink_statustext_message(M.MAV_SEVERITY_ERROR, b"WPM: Set current: out of bounds"))
            return False
        self.server.current_seq = seq
        c = self.v.commander
        if c.mission_legs:
            index = next((k for k, leg in enumerate(c.mission_legs) if leg.seq >= seq), len(c.mission_legs))
            if c.mission_run is not None and c.mode == c.mode.AUTO_MISSION:
                c.start_mission(index, self.v.pos().copy(), self.v.yaw())
            else:
                c.mission_run = MissionRun(c.mission_legs, index)  # where AUTO.MISSION will start
        self._next_current_s = 0.0  # broadcast MISSION_CURRENT now
        return True

    # ---------------------------------------------------------------- outgoing
    def _emit(self, link: MavLink, out) -> None:
        for o in out:
            if isinstance(o, OutRequest):
                link.send(M.MAVLink_mission_request_int_message(o.partner[0], o.partner[1], o.seq, o.mission_type))
            elif isinstance(o, OutAck):
                link.send(M.MAVLink_mission_ack_message(o.partner[0], o.partner[1], int(o.result), o.mission_type))
            elif isinstance(o, OutCount):
                link.send(M.MAVLink_mission_count_message(o.partner[0], o.partner[1], o.count, o.mission_type))
            elif isinstance(o, OutItem):
                it = o.item
                link.send(M.MAVLink_mission_item_int_message(
                    o.partner[0], o.partner[1], it.seq, it.frame, it.command, it.current, it.autocontinue,
                    it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, it.mission_type))
            elif isinstance(o, OutText):
                link.send(M.MAVLink_statustext_message(M.MAV_SEVERITY_CRITICAL, o.text.encode()[:50]))
            elif isinstance(o, PlanChanged):
                self._apply(o.mission_type)

    def _apply(self, mtype: MavMissionType) -> None:
        """An accepted plan takes effect: fence geometry, mission legs (local NED of this vehicle)."""
        v, c = self.v, self.v.commander
        plan = self.server.plans[mtype]
        if mtype == MavMissionType.FENCE:
            def to_ne(lat: float, lon: float) -> tuple[float, float]:
                ned = v.world.geodetic_to_ned(v.slot, lat, lon, 0.0)
                return float(ned[0]), float(ned[1])
            fence = geofence.build_fence(_vertices(plan), to_ne)
            c.fence = None if fence.empty else fence
            c.geofence_active = False
            c.events.append(f"geofence: {len(fence.polygons)} polygons, {len(fence.circles)} circles")
        elif mtype == MavMissionType.RALLY:  # RTL flies to the nearest of home and these (RTL_TYPE=0)
            c.rally_ned = [np.asarray(v.world.geodetic_to_ned(v.slot, it.x * 1e-7, it.y * 1e-7,
                                                              it.z + (v.home_alt_amsl() if it.frame in
                                                                      GLOBAL_RELATIVE_FRAMES else 0.0)), dtype=float)
                           for it in plan]
            c.events.append(f"rally: {len(plan)} points")
        elif mtype == MavMissionType.MISSION:
            legs = legs_from_items(plan, lambda lat, lon, alt: v.world.geodetic_to_ned(v.slot, lat, lon, alt),
                                   v.home_alt_amsl(), float(c.params["NAV_ACC_RAD"]))
            c.mission_legs = legs or None
            if c.mode == c.mode.AUTO_MISSION:
                if legs:
                    c.start_mission(0, v.pos().copy(), v.yaw())
                else:
                    c.set_mode(c.mode.AUTO_LOITER, v.t, v.pos().copy(), v.yaw())
            else:
                c.mission_run = None
            self._next_current_s = 0.0

    def _broadcast(self, msg) -> None:
        for link in self.v.links():
            link.send(msg)

    def send_due(self, t: float) -> None:
        if self._link is not None:
            self._emit(self._link, self.server.tick(t))
        c = self.v.commander
        if c.mission_reached:
            for seq in c.mission_reached:
                self._broadcast(M.MAVLink_mission_item_reached_message(seq))
            c.mission_reached.clear()
        run = c.mission_run
        if run is not None:
            self.server.current_seq = run.current_seq
        total = len(self.server.plans[MavMissionType.MISSION])
        current = (self.server.current_seq, self._state(total))
        if total == 0 and self._last_current is None:
            return  # nothing to report until a mission exists
        if current != self._last_current or t >= self._next_current_s:
            self._next_current_s = t + MISSION_CURRENT_PERIOD_S
            self._last_current = current
            in_mission = 1 if c.mode == c.mode.AUTO_MISSION else 2
            self._broadcast(M.MAVLink_mission_current_message(current[0], total, current[1], in_mission))

    def _state(self, total: int) -> int:
        c = self.v.commander
        if total == 0:
            return STATE_NO_MISSION
        run = c.mission_run
        if run is None:
            return STATE_NOT_STARTED
        if run.finished:
            return STATE_COMPLETE
        return STATE_ACTIVE if c.mode == c.mode.AUTO_MISSION else STATE_PAUSED


def _item_from(msg) -> MissionItem:
    """MISSION_ITEM_INT as is; the deprecated MISSION_ITEM (float degrees) in global frames scaled."""
    x, y = msg.x, msg.y
    if msg.get_msgId() == M.MAVLINK_MSG_ID_MISSION_ITEM:
        if msg.frame in GLOBAL_FRAMES:
            x, y = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
        else:
            x, y = int(round(msg.x * 1e4)), int(round(msg.y * 1e4))
    return MissionItem.from_message(msg, x=int(x), y=int(y))

