"""The PX4-like MAVLink surface of one vehicle: what it does with each incoming message.

``VehicleSurface`` connects a ``Commander`` (modes, failsafes) and the shared simulation state (``World``) to
two ``MavLink`` endpoints, the API link and the GCS link, as PX4 SITL has them. Handlers
validate everything before it can reach the commander; telemetry (``vehicles.telemetry``) is
sent on simulated-time intervals, adjustable per link with SET_MESSAGE_INTERVAL and
REQUEST_MESSAGE.
"""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from px4_contract import PARAMS, PARAMS_BY_NAME, decode_param_value, encode_custom_mode, encode_param_value
from px4_contract import flight_mode_from_custom
from vehicles.commander import Commander, OffboardSetpoint, Params
from vehicles.link import MavLink, Verifier
from vehicles.mav_enums import FORCE_DISARM_MAGIC, MAV_TYPE_GCS, MavCmd, MavFrame, MavResult, ModeFlag
from vehicles.mission_service import MISSION_COMMANDS, MISSION_MSG_IDS, MissionService
from vehicles.telemetry import BUILDERS, TELEMETRY_PROFILES, Streams
from vehicles.world import World

M = mavlink
MAX_POS_M = 1.0e4
MAX_VEL_M_S = 50.0
MAX_YAW_RATE = 20.0
ATTITUDE_IGNORE = 128  # SET_ATTITUDE_TARGET type_mask: ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
NAN3 = np.full(3, math.nan)
NAN3.flags.writeable = False
class VehicleSurface:
    def __init__(self, world: World, slot: int, sysid: int, params: Params, telemetry: str = "lean") -> None:
        self.world = world
        self.slot = slot
        self.sysid = sysid
        self.params = params
        self.commander = Commander(slot, sysid, params)
        self.missions = MissionService(self)
        self.api: MavLink | None = None
        self.gcs: MavLink | None = None
        phase = (slot * 0.0137) % 1.0
        api_rates, gcs_rates = TELEMETRY_PROFILES[telemetry]
        self.streams: dict[str, Streams] = {"api": Streams(api_rates, phase), "gcs": Streams(gcs_rates, phase)}
        self.heartbeats_sent = 0
        self.position_target: tuple | None = None
        self._events_reported = 0
        self.signing_key: bytes | None = None  # the key both links sign with (set by the fleet, SETUP_SIGNING)
        self.signing_log: list[str] = []  # what SETUP_SIGNING did, for tests and logs

    # ---- state accessors ------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.world.sim_t

    def pos(self) -> np.ndarray:
        return self.world.state.pos_ned[self.slot]

    def yaw(self) -> float:
        return float(self.world.state.att_rad[self.slot, 2])

    def home_alt_amsl(self) -> float:
        return float(self.world.state.origin_alt_m[self.slot] - self.commander.home_ned[2])

    def links(self):
        return [link for link in (self.api, self.gcs) if link is not None]

    # ---- incoming ---------------------------------------------------------------------
    def handle(self, link: MavLink, msg) -> None:
        mid = msg.get_msgId()
        if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
            if msg.type == MAV_TYPE_GCS:
                self.commander.on_gcs_heartbeat(self.t)
        elif mid == M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
            self._on_setpoint(link, msg)
        elif mid == M.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET:
            self._on_attitude(link, msg)
        elif mid == M.MAVLINK_MSG_ID_FOLLOW_TARGET:
            self._on_follow_target(msg)
        elif mid == M.MAVLINK_MSG_ID_SETUP_SIGNING:
            self._on_setup_signing(msg)
        elif mid in (M.MAVLINK_MSG_ID_COMMAND_LONG, M.MAVLINK_MSG_ID_COMMAND_INT):
            self._on_command(link, msg)
        elif mid == M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
            if self._for_us(msg):
                for index in range(len(PARAMS)):
                    self._send_param(link, index)
        elif mid == M.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            if self._for_us(msg):
                index = msg.param_index
                if index < 0:
                    names = [p.name for p in PARAMS]
                    name = _param_name(msg.param_id)
                    index = names.index(name) if name in names else -1
                if 0 <= index < len(PARAMS):
                    self._send_param(link, index)
        elif mid == M.MAVLINK_MSG_ID_PARAM_SET:
            if self._for_us(msg):
                name = _param_name(msg.param_id)
                spec = PARAMS_BY_NAME.get(name)
                if spec is not None:
                    value = decode_param_value(msg.param_value, spec.type)
                    self.params.set(name, value)
                    self._send_param(link, [p.name for p in PARAMS].index(name))
        elif mid in MISSION_MSG_IDS:
            self.missions.handle(link, msg)
        elif mid == M.MAVLINK_MSG_ID_TIMESYNC:
            if msg.tc1 == 0:
                link.send(M.MAVLink_timesync_message(int(self.t * 1e9), msg.ts1))
        elif mid in (M.MAVLINK_MSG_ID_SYSTEM_TIME, M.MAVLINK_MSG_ID_RADIO_STATUS,
                     M.MAVLINK_MSG_ID_MANUAL_CONTROL):
            pass
        else:
            link.counters.unknown += 1

    def _for_us(self, msg) -> bool:
        ok = msg.target_system in (0, self.sysid)
        if not ok:
            self.world.counters[self.slot].not_for_us += 1
        return ok

    def _send_param(self, link: MavLink, index: int) -> None:
        spec = PARAMS[index]
        link.send(M.MAVLink_param_value_message(
            spec.name.encode(), encode_param_value(self.params[spec.name], spec.type), int(spec.type),
            len(PARAMS), index))

    def _on_setpoint(self, link: MavLink, msg) -> None:
        counters = self.world.counters[self.slot]
        if msg.target_system not in (0, self.sysid):
            counters.not_for_us += 1
            return
        sp = self._parse_setpoint(msg)
        if sp is None:
            counters.bad_setpoint += 1
            return
        self.position_target = (msg.coordinate_frame, msg.type_mask, sp)
        self.commander.on_setpoint(sp, self.t)

    def _on_attitude(self, link: MavLink, msg) -> None:
        """SET_ATTITUDE_TARGET (what MAVSDK's ``offboard.set_attitude`` streams): PX4 flies the
        quaternion's roll, pitch and yaw at the given normalised thrust in OFFBOARD. Body rates
        alone (attitude ignored, type_mask bit 7) are not modelled and dropped as bad setpoints."""
        counters = self.world.counters[self.slot]
        if msg.target_system not in (0, self.sysid):
            counters.not_for_us += 1
            return
        q = [float(x) for x in msg.q]
        norm = math.sqrt(sum(x * x for x in q)) if all(math.isfinite(x) for x in q) else 0.0
        thrust = float(msg.thrust)
        if msg.type_mask & ATTITUDE_IGNORE or not 0.5 < norm < 1.5 or not (math.isfinite(thrust)
                                                                           and 0.0 <= thrust <= 1.0):
            counters.bad_setpoint += 1
            return
        w, x, y, z = (c / norm for c in q)
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        self.commander.on_setpoint(OffboardSetpoint(NAN3, NAN3, yaw, math.nan, (roll, pitch, thrust)), self.t)

    def _on_setup_signing(self, msg) -> None:
        """SETUP_SIGNING as PX4 takes it (docs.px4.io "MAVLink Message Signing"): on any link,
        broadcast or addressed to us; refused while armed; with no key it is taken unsigned, with a
        key only signed with that key (the link has already dropped anything else: SETUP_SIGNING is
        not on the unsigned allowlist); an all-zero key and timestamp turns signing off, any other
        key replaces the one both links sign and check with. MAVLink has no answer to it."""
        if msg.target_system not in (0, self.sysid) or msg.target_component not in (0, 1):
            self.world.counters[self.slot].not_for_us += 1
            return
        key, stamp = bytes(msg.secret_key), int(msg.initial_timestamp)
        if self.commander.armed:
            self.signing_log.append("SETUP_SIGNING refused: armed")
            return
        if key == bytes(32) and stamp != 0:
            self.signing_log.append("SETUP_SIGNING refused: all-zero key")
            return
        new_key = None if key == bytes(32) else key
        verifier = Verifier(new_key) if new_key else None  # one replay table for both links, as at start
        for link in self.links():
            link.set_key(new_key, verifier, stamp)
        self.signing_key = new_key
        self.signing_log.append("signing key set" if new_key else "signing off")

    def _on_follow_target(self, msg) -> None:
        """FOLLOW_TARGET (no target fields: PX4 takes it from whoever sends it): the target's
        lat/lon (1e7 deg), AMSL altitude and, when est_capabilities says so, its velocity."""
        lat, lon, alt = msg.lat * 1e-7, msg.lon * 1e-7, float(msg.alt)
        if not (-90 <= lat <= 90 and -180 <= lon <= 180) or (msg.lat == 0 and msg.lon == 0):
            self.world.counters[self.slot].bad_setpoint += 1
            return
        alt = alt if math.isfinite(alt) else self.home_alt_amsl()
        ned = np.asarray(self.world.geodetic_to_ned(self.slot, lat, lon, alt), dtype=float)
        vel = np.array([float(v) for v in msg.vel])
        given = bool(msg.est_capabilities & 2) and bool(np.all(np.isfinite(vel))) and float(np.abs(vel).max()) <= MAX_VEL_M_S
        self.commander.follow.measure(self.t, ned, vel if given else None, float(self.params["FLW_TGT_RS"]))

    def _parse_setpoint(self, msg) -> OffboardSetpoint | None:
        mask = msg.type_mask
        pos = np.array([msg.x, msg.y, msg.z], dtype=float)
        vel = np.array([msg.vx, msg.vy, msg.vz], dtype=float)
        for axis in range(3):
            if mask & (1 << axis):
                pos[axis] = math.nan
            elif not (math.isfinite(pos[axis]) and abs(pos[axis]) <= MAX_POS_M):
                return None
            if mask & (8 << axis):
                vel[axis] = math.nan
            elif not (math.isfinite(vel[axis]) and abs(vel[axis]) <= MAX_VEL_M_S):
                return None
        if np.all(np.isnan(pos)) and np.all(np.isnan(vel)):
            return None      # acceleration/thrust-only setpoints are not supported
        yaw = math.nan if mask & 0x400 else float(msg.yaw)
        yawrate = math.nan if mask & 0x800 else float(msg.yaw_rate)
        if not (math.isnan(yaw) or (math.isfinite(yaw) and abs(yaw) <= 4 * math.pi)):
            return None
        if not (math.isnan(yawrate) or (math.isfinite(yawrate) and abs(yawrate) <= MAX_YAW_RATE)):
            return None
        frame = msg.coordinate_frame
        here = self.pos()
        if frame == MavFrame.LOCAL_NED:
            pass
        elif frame in (MavFrame.LOCAL_OFFSET_NED, MavFrame.BODY_NED, MavFrame.BODY_OFFSET_NED):
            if frame != MavFrame.LOCAL_OFFSET_NED:
                c, s = math.cos(self.yaw()), math.sin(self.yaw())
                pos[0], pos[1] = c * pos[0] - s * pos[1], s * pos[0] + c * pos[1]
                vel[0], vel[1] = c * vel[0] - s * vel[1], s * vel[0] + c * vel[1]
            pos = pos + here
        else:
            return None
        return OffboardSetpoint(pos, vel, yaw, yawrate)

    def _on_command(self, link: MavLink, msg) -> None:
        if msg.target_system not in (0, self.sysid) or msg.target_component not in (0, 1):
            self.world.counters[self.slot].not_for_us += 1
            return
        params = [msg.param1, msg.param2, msg.param3, msg.param4]
        if msg.get_msgId() == M.MAVLINK_MSG_ID_COMMAND_INT:
            params += [msg.x * 1e-7, msg.y * 1e-7, msg.z]
        else:
            params += [msg.param5, msg.param6, msg.param7]
        then = None
        try:
            result, then = self._command(link, int(msg.command), params)
        except (ValueError, OverflowError):
            result = MavResult.DENIED
        link.send(M.MAVLink_command_ack_message(msg.command, int(result), 0, 0,
                                                msg.get_srcSystem(), msg.get_srcComponent()))
        if then is not None:
            then()

    def _command(self, link: MavLink, command: int, p: list[float]):
        c = self.commander
        t, pos, yaw = self.t, self.pos().copy(), self.yaw()
        if command == MavCmd.COMPONENT_ARM_DISARM:
            if p[0] == 1.0:
                return c.arm(t, pos, yaw), None
            if p[0] == 0.0:
                return c.disarm(force=int(p[1]) == FORCE_DISARM_MAGIC), None
            return MavResult.DENIED, None
        if command == MavCmd.DO_SET_MODE:
            if not int(p[0]) & ModeFlag.CUSTOM_MODE_ENABLED:
                return MavResult.DENIED, None
            mode = flight_mode_from_custom(encode_custom_mode(int(p[1]), int(p[2])))
            if mode is None:
                return MavResult.UNSUPPORTED, None
            return c.set_mode(mode, t, pos, yaw), None
        if command == MavCmd.NAV_TAKEOFF:
            return c.takeoff(p[6], pos, yaw, t, self.home_alt_amsl()), None
        if command == MavCmd.NAV_LAND:
            return c.land(pos, yaw), None
        if command == MavCmd.NAV_RETURN_TO_LAUNCH:
            return c.rtl(pos, yaw), None
        if command == MavCmd.DO_REPOSITION:    # param4 yaw (deg), 5/6 lat/lon (deg), 7 alt AMSL (m)
            lat, lon, alt = p[4], p[5], p[6]
            target = np.full(3, math.nan)
            if math.isfinite(lat) and math.isfinite(lon) and (lat, lon) != (0.0, 0.0):
                if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                    return MavResult.DENIED, None
                target[:2] = self.world.geodetic_to_ned(self.slot, lat, lon, 0.0)[:2]
            if math.isfinite(alt):
                target[2] = self.world.geodetic_to_ned(self.slot, math.nan, math.nan, alt)[2]
            if np.any(np.isfinite(target)) and np.nanmax(np.abs(target - pos)) > MAX_POS_M:
                return MavResult.DENIED, None
            yaw_sp = math.radians(p[3]) if math.isfinite(p[3]) else math.nan
            return c.reposition(target, yaw_sp, pos, yaw), None
        if command == MavCmd.DO_FLIGHTTERMINATION:
            if p[0] > 0.5:
                return c.terminate(), None
            return MavResult.ACCEPTED, None
        if command in MISSION_COMMANDS:
            return self.missions.command(command, p), None
        if command == MavCmd.SET_MESSAGE_INTERVAL:
            mid = int(p[0])
            if mid not in BUILDERS:
                return MavResult.UNSUPPORTED, None
            self.streams[link.name].set_interval(mid, p[1], t)
            return MavResult.ACCEPTED, None
        if command == MavCmd.REQUEST_MESSAGE:
            mid = int(p[0])
            if mid not in BUILDERS:
                return MavResult.UNSUPPORTED, None
            return MavResult.ACCEPTED, lambda: link.send(BUILDERS[mid](self))
        if command == MavCmd.REQUEST_AUTOPILOT_CAPABILITIES:
            return MavResult.ACCEPTED, lambda: link.send(BUILDERS[M.MAVLINK_MSG_ID_AUTOPILOT_VERSION](self))
        if command == MavCmd.GET_HOME_POSITION:
            return MavResult.ACCEPTED, lambda: link.send(BUILDERS[M.MAVLINK_MSG_ID_HOME_POSITION](self))
        return MavResult.UNSUPPORTED, None

    # ---- outgoing ---------------------------------------------------------------------
    def send_due(self, t: float) -> None:
        events = self.commander.events
        if len(events) > self._events_reported:      # failsafes and auto-disarms, as PX4 reports them
            for text in events[self._events_reported:]:
                msg = M.MAVLink_statustext_message(M.MAV_SEVERITY_WARNING, text.encode()[:50])
                for link in self.links():
                    link.send(msg)
            self._events_reported = len(events)
        self.missions.send_due(t)
        for link in self.links():
            streams = self.streams[link.name]
            if t < streams.earliest:
                continue
            for mid in streams.due(t):
                if mid != M.MAVLINK_MSG_ID_HEARTBEAT and link.partner is None:
                    continue      # only heartbeats until someone listens (saves CPU at scale)
                link.send(BUILDERS[mid](self))
                if mid == M.MAVLINK_MSG_ID_HEARTBEAT:
                    self.heartbeats_sent += 1


def _param_name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]
