"""Flying an uploaded mission (AUTO.MISSION) and an orbit (Orbit mode), as pure state machines.

``legs_from_items`` turns the stored MISSION plan into legs in the vehicle's local NED;
``MissionRun.step`` says, once per outer-loop period, what the vehicle should track for the
current leg and which items it has just reached (the commander sends MISSION_ITEM_REACHED and
MISSION_CURRENT for them). Items (MAVLink common, MAV_CMD): NAV_WAYPOINT (param1 hold time s,
param2 acceptance radius m), NAV_LOITER_UNLIM, NAV_TAKEOFF (altitude z), NAV_LAND (lat/lon, or 0/0
for "here"), NAV_RETURN_TO_LAUNCH, and the items without a position (MAV_FRAME_MISSION) that
MAVSDK's Mission plugin sends: DO_CHANGE_SPEED (param2 m/s: the cruise speed from there on),
NAV_DELAY (param1 s: hold where it is), and the camera/gimbal/mount/ROI/actuator items, which
these vehicles, having no payload, pass over as PX4 does without one. Positions are global
(frames GLOBAL[_INT] AMSL, GLOBAL_RELATIVE_ALT[_INT] above home); other items are refused on
upload as UNSUPPORTED, as PX4's mavlink_mission.cpp refuses what it does not parse.

``orbit_setpoint`` is PX4's Orbit mode for multicopters (docs.px4.io, "Orbit (Multicopter)"):
circle a centre at a radius (positive: clockwise seen from above), at a tangential speed of at
most 10 m/s and at most 2 m/s^2 of centripetal acceleration, by default facing the centre.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from px4_contract.mavlink_enums import MavCmd, MavFrame, MavMissionResult
from vehicles.mission_protocol import MissionItem

DEFAULT_ACCEPTANCE_M = 10.0  # PX4's NAV_ACC_RAD default: an item with param2 = 0 is accepted within it
ALT_ACCEPTANCE_M = 0.8  # PX4's NAV_MC_ALT_RAD
TAKEOFF_REACHED_M = 0.3
ORBIT_RADIUS_MIN_M = 1.0
ORBIT_RADIUS_MAX_M = 100.0
ORBIT_SPEED_MAX_M_S = 10.0
ORBIT_CENTRIPETAL_MAX_M_S2 = 2.0
ORBIT_DEFAULT_SPEED_M_S = 1.0

GLOBAL_AMSL_FRAMES = frozenset({MavFrame.GLOBAL, MavFrame.GLOBAL_INT})
GLOBAL_RELATIVE_FRAMES = frozenset({MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT})
GLOBAL_FRAMES = GLOBAL_AMSL_FRAMES | GLOBAL_RELATIVE_FRAMES
NAV_WITH_POSITION = frozenset({MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_TAKEOFF, MavCmd.NAV_LAND})
# What PX4's MavlinkMissionManager::parse_mavlink_mission_item accepts in MAV_FRAME_MISSION and
# only a payload acts on (PX4 hands them to the camera, gimbal or actuator; these vehicles have none)
PAYLOAD_COMMANDS = frozenset({
    MavCmd.DO_CONTROL_VIDEO, MavCmd.DO_DIGICAM_CONTROL, MavCmd.DO_MOUNT_CONFIGURE, MavCmd.DO_MOUNT_CONTROL,
    MavCmd.DO_SET_CAM_TRIGG_DIST, MavCmd.DO_SET_CAM_TRIGG_INTERVAL, MavCmd.DO_SET_ACTUATOR, MavCmd.DO_LAND_START,
    MavCmd.DO_SET_ROI_WPNEXT_OFFSET, MavCmd.DO_SET_ROI_NONE, MavCmd.SET_CAMERA_MODE, MavCmd.SET_CAMERA_FOCUS,
    MavCmd.DO_GIMBAL_MANAGER_PITCHYAW, MavCmd.DO_GIMBAL_MANAGER_CONFIGURE, MavCmd.IMAGE_START_CAPTURE,
    MavCmd.IMAGE_STOP_CAPTURE, MavCmd.DO_TRIGGER_CONTROL, MavCmd.VIDEO_START_CAPTURE, MavCmd.VIDEO_STOP_CAPTURE})
NO_POSITION_COMMANDS = PAYLOAD_COMMANDS | {MavCmd.DO_CHANGE_SPEED, MavCmd.NAV_DELAY}
MISSION_COMMANDS = NAV_WITH_POSITION | NO_POSITION_COMMANDS | {MavCmd.NAV_RETURN_TO_LAUNCH}
SPEED_DEFAULT = -2.0  # DO_CHANGE_SPEED param2: back to the vehicle's default (MPC_XY_CRUISE); -1: no change


def check_global(item: MissionItem) -> MavMissionResult:
    """A global item's frame and coordinates (degrees * 1e7 within range, z finite)."""
    if item.frame not in GLOBAL_FRAMES:
        return MavMissionResult.UNSUPPORTED_FRAME
    if not -900_000_000 <= item.x <= 900_000_000:
        return MavMissionResult.INVALID_PARAM5_X
    if not -1_800_000_000 <= item.y <= 1_800_000_000:
        return MavMissionResult.INVALID_PARAM6_Y
    if not math.isfinite(item.z):
        return MavMissionResult.INVALID_PARAM7
    return MavMissionResult.ACCEPTED


def check_mission_item(item: MissionItem) -> MavMissionResult:
    if item.command not in MISSION_COMMANDS:
        return MavMissionResult.UNSUPPORTED
    if item.command in NAV_WITH_POSITION:
        result = check_global(item)
        if result != MavMissionResult.ACCEPTED:
            return result
    elif item.command in NO_POSITION_COMMANDS and item.frame != MavFrame.MISSION:
        return MavMissionResult.UNSUPPORTED_FRAME  # PX4 parses these in MAV_FRAME_MISSION only
    if item.command == MavCmd.NAV_WAYPOINT:
        if not (math.isfinite(item.param1) and item.param1 >= 0):
            return MavMissionResult.INVALID_PARAM1
        if not (math.isfinite(item.param2) and item.param2 >= 0):
            return MavMissionResult.INVALID_PARAM2
    return MavMissionResult.ACCEPTED


class LegKind(enum.Enum):
    WAYPOINT = "waypoint"
    LOITER = "loiter"
    TAKEOFF = "takeoff"
    LAND = "land"
    RTL = "rtl"
    SPEED = "speed"  # DO_CHANGE_SPEED: hold_s carries the speed (m/s; <= 0: see SPEED_DEFAULT)
    DELAY = "delay"  # NAV_DELAY: hold where the vehicle is for hold_s
    PAYLOAD = "payload"  # camera, gimbal, ...: passed over


@dataclass(frozen=True, eq=False)
class Leg:
    seq: int
    kind: LegKind
    target_ned: np.ndarray  # (3,) local NED; NaN components: where the vehicle is when the leg starts
    hold_s: float = 0.0
    acceptance_m: float = DEFAULT_ACCEPTANCE_M


# (lat_deg, lon_deg, alt_amsl_m) -> local NED (3,), NaN in, NaN out per component
ToNed = Callable[[float, float, float], np.ndarray]


def legs_from_items(items: Sequence[MissionItem], to_ned: ToNed, home_alt_amsl_m: float,
                    default_acceptance_m: float = DEFAULT_ACCEPTANCE_M) -> list[Leg]:
    """The plan as legs; a waypoint's acceptance radius is its param2, or when that is 0 the
    vehicle's NAV_ACC_RAD (``default_acceptance_m``), as PX4 reads it."""
    legs = []
    for item in items:
        if item.command == MavCmd.NAV_RETURN_TO_LAUNCH:
            legs.append(Leg(item.seq, LegKind.RTL, np.full(3, math.nan)))
            continue
        if item.command == MavCmd.DO_CHANGE_SPEED:
            speed = float(item.param2) if math.isfinite(item.param2) else -1.0
            legs.append(Leg(item.seq, LegKind.SPEED, np.full(3, math.nan), speed))
            continue
        if item.command == MavCmd.NAV_DELAY:
            delay = float(item.param1) if math.isfinite(item.param1) and item.param1 > 0 else 0.0
            legs.append(Leg(item.seq, LegKind.DELAY, np.full(3, math.nan), delay))
            continue
        if item.command in PAYLOAD_COMMANDS:
            legs.append(Leg(item.seq, LegKind.PAYLOAD, np.full(3, math.nan)))
            continue
        lat, lon = item.x * 1e-7, item.y * 1e-7
        if item.x == 0 and item.y == 0:  # 0/0: "here" (PX4 reads it so for take-off and land)
            lat = lon = math.nan
        alt = item.z + home_alt_amsl_m if item.frame in GLOBAL_RELATIVE_FRAMES else item.z
        target = np.asarray(to_ned(lat, lon, alt), dtype=float)
        if item.command == MavCmd.NAV_WAYPOINT:
            accept = item.param2 if item.param2 > 0 else default_acceptance_m
            legs.append(Leg(item.seq, LegKind.WAYPOINT, target, float(item.param1), float(accept)))
        elif item.command == MavCmd.NAV_LOITER_UNLIM:
            legs.append(Leg(item.seq, LegKind.LOITER, target))
        elif item.command == MavCmd.NAV_TAKEOFF:
            target[:2] = math.nan  # a multicopter climbs where it stands
            legs.append(Leg(item.seq, LegKind.TAKEOFF, target))
        elif item.command == MavCmd.NAV_LAND:
            target[2] = math.nan
            legs.append(Leg(item.seq, LegKind.LAND, target))
    return legs


@dataclass(frozen=True, eq=False)
class Guidance:
    """What the current leg wants: a position setpoint (NaN: not controlled), a descent, RTL."""

    kind: LegKind | None  # None: the mission is over
    pos_sp_ned: np.ndarray
    descend: bool = False
    rtl: bool = False


class MissionRun:
    """The current leg and its progress. ``step`` returns (guidance, seqs reached this step)."""

    def __init__(self, legs: Sequence[Leg], start_index: int = 0) -> None:
        self.legs = list(legs)
        self.index = max(0, min(start_index, len(self.legs)))
        self._target: np.ndarray | None = None
        self._arrived_s: float | None = None
        self.cruise_m_s: float | None = None  # set by DO_CHANGE_SPEED; None: the vehicle's MPC_XY_CRUISE

    @property
    def finished(self) -> bool:
        return self.index >= len(self.legs)

    @property
    def current_seq(self) -> int:
        return self.legs[self.index].seq if not self.finished else (self.legs[-1].seq + 1 if self.legs else 0)

    def _resolve(self, leg: Leg, pos: np.ndarray) -> np.ndarray:
        if self._target is None:
            self._target = np.where(np.isnan(leg.target_ned), pos, leg.target_ned)
            if leg.kind == LegKind.LAND:
                self._target[2] = math.nan
        return self._target

    def _advance(self) -> None:
        self.index += 1
        self._target = None
        self._arrived_s = None

    def step(self, t_s: float, pos_ned: np.ndarray, landed: bool) -> tuple[Guidance, list[int]]:
        reached: list[int] = []
        while not self.finished:
            leg = self.legs[self.index]
            target = self._resolve(leg, pos_ned)
            if leg.kind == LegKind.RTL:
                reached.append(leg.seq)
                self._advance()
                return Guidance(LegKind.RTL, target, rtl=True), reached
            if leg.kind == LegKind.SPEED:  # PX4: > 0 sets the cruise speed, -2 the default, else no change
                if leg.hold_s > 0:
                    self.cruise_m_s = leg.hold_s
                elif leg.hold_s == SPEED_DEFAULT:
                    self.cruise_m_s = None
            elif leg.kind == LegKind.DELAY:
                if self._arrived_s is None:
                    self._arrived_s = t_s
                if t_s - self._arrived_s < leg.hold_s:
                    return Guidance(leg.kind, target), reached
            elif leg.kind == LegKind.TAKEOFF:
                if pos_ned[2] - target[2] > TAKEOFF_REACHED_M:  # still below the take-off height
                    return Guidance(leg.kind, target), reached
            elif leg.kind == LegKind.LAND:
                hor = math.hypot(pos_ned[0] - target[0], pos_ned[1] - target[1])
                if not landed:
                    if hor > leg.acceptance_m:  # get above the landing point first, then descend
                        return Guidance(leg.kind, np.array([target[0], target[1], pos_ned[2]])), reached
                    return Guidance(leg.kind, target, descend=True), reached
            elif leg.kind == LegKind.LOITER:
                return Guidance(leg.kind, target), reached
            elif leg.kind == LegKind.PAYLOAD:
                pass  # no camera, gimbal or actuator to hand it to
            else:  # WAYPOINT
                hor = math.hypot(pos_ned[0] - target[0], pos_ned[1] - target[1])
                if hor > leg.acceptance_m or abs(pos_ned[2] - target[2]) > ALT_ACCEPTANCE_M:
                    return Guidance(leg.kind, target), reached
                if self._arrived_s is None:
                    self._arrived_s = t_s
                if t_s - self._arrived_s < leg.hold_s:
                    return Guidance(leg.kind, target), reached
            reached.append(leg.seq)
            last = target
            self._advance()
            if self.finished:
                return Guidance(None, last), reached
        return Guidance(None, np.array(pos_ned, dtype=float)), reached


# --------------------------------------------------------------------------- orbit
class OrbitYaw(enum.IntEnum):
    """ORBIT_YAW_BEHAVIOUR (MAVLink common)."""

    FRONT_TO_CENTER = 0
    INITIAL_HEADING = 1
    UNCONTROLLED = 2
    FRONT_TANGENT = 3
    RC_CONTROLLED = 4


@dataclass(frozen=True, slots=True)
class Orbit:
    center_ne: tuple[float, float]
    down_m: float  # altitude of the circle, local NED down
    radius_m: float  # > 0: clockwise seen from above (north towards east), < 0: counter-clockwise
    speed_m_s: float  # tangential, >= 0
    yaw: OrbitYaw
    initial_yaw_rad: float


def make_orbit(center_ne: tuple[float, float], down_m: float, radius_m: float, speed_m_s: float, yaw: int,
               initial_yaw_rad: float) -> Orbit:
    """Clamp to what PX4's Orbit mode flies: 1 m <= |radius| <= 100 m, speed <= 10 m/s and
    speed^2/radius <= 2 m/s^2; unknown yaw behaviours face the centre."""
    r = math.copysign(min(max(abs(radius_m), ORBIT_RADIUS_MIN_M), ORBIT_RADIUS_MAX_M), radius_m or 1.0)
    v = min(abs(speed_m_s), ORBIT_SPEED_MAX_M_S, math.sqrt(ORBIT_CENTRIPETAL_MAX_M_S2 * abs(r)))
    try:
        behaviour = OrbitYaw(int(yaw))
    except ValueError:
        behaviour = OrbitYaw.FRONT_TO_CENTER
    return Orbit((float(center_ne[0]), float(center_ne[1])), float(down_m), r, v, behaviour, float(initial_yaw_rad))


def orbit_setpoint(orbit: Orbit, pos_ned: np.ndarray, yaw_rad: float, *, radius_m: float | None = None
                   ) -> tuple[np.ndarray, np.ndarray, float]:
    """(pos_sp (3,), vel_ff (3,), yaw_sp): the nearest point of the circle (of ``radius_m`` when
    given, the guidance's corrected radius, else the orbit's), the tangential velocity there, and
    the heading the yaw behaviour asks for."""
    cn, ce = orbit.center_ne
    dn, de = pos_ned[0] - cn, pos_ned[1] - ce
    theta = math.atan2(de, dn) if math.hypot(dn, de) > 1e-6 else 0.0
    r = abs(orbit.radius_m) if radius_m is None else radius_m
    direction = 1.0 if orbit.radius_m > 0 else -1.0
    pos_sp = np.array([cn + r * math.cos(theta), ce + r * math.sin(theta), orbit.down_m])
    tangent = direction * np.array([-math.sin(theta), math.cos(theta)])
    vel_ff = np.array([tangent[0] * orbit.speed_m_s, tangent[1] * orbit.speed_m_s, 0.0])
    if orbit.yaw == OrbitYaw.INITIAL_HEADING:
        yaw = orbit.initial_yaw_rad
    elif orbit.yaw == OrbitYaw.UNCONTROLLED:
        yaw = yaw_rad
    elif orbit.yaw == OrbitYaw.FRONT_TANGENT:
        yaw = math.atan2(tangent[1], tangent[0])
    else:
        yaw = math.atan2(-de, -dn)
    return pos_sp, vel_ff, yaw
