"""Per-vehicle flight modes, commands and failsafes, as PX4's commander/navigator behave.

A ``Commander`` owns one vehicle's modes and decides, once per outer-loop period, what the
vectorised controller should track (position/velocity/yaw setpoints with NaN for "not
controlled") and what the motors do. All times are simulated seconds, so every timeout scales
with the speed factor.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from px4_contract import PARAMS_BY_NAME, DllAction, FlightMode, GeofenceAction, OffboardLossAction
import vehicles.geofence as geofence
from vehicles.backend import MotorState
from vehicles.mav_enums import LandedState, MavResult
import vehicles.navigator as navigator
from vehicles.follow import FollowTarget
from vehicles.mission_exec import Leg, MissionRun, Orbit

log = logging.getLogger(__name__)

TAKEOFF_REACHED_M = 0.3
TOOK_OFF_AGL_M = 0.5
LANDED_AGL_M = 0.2
LANDED_SPEED_M_S = 0.5
LANDED_HOLD_S = 0.3
OFFBOARD_MIN_RATE_HZ = 2.0
FENCE_CHECK_PERIOD_S = 0.1   # the geofence is checked at 10 Hz
NAN3 = np.full(3, math.nan)
NAN3.flags.writeable = False


@dataclass(frozen=True, eq=False)
class OffboardSetpoint:
    """A validated SET_POSITION_TARGET_LOCAL_NED in the vehicle's local NED (NaN: not given)."""

    pos_ned: np.ndarray
    vel_ned: np.ndarray
    yaw_rad: float
    yawrate_rad_s: float
    # SET_ATTITUDE_TARGET instead: (roll rad, pitch rad, normalised thrust 0..1), yaw in yaw_rad
    attitude: tuple[float, float, float] | None = None


class Params:
    """One vehicle's PX4 parameter table (name -> value), with change callbacks."""

    def __init__(self, overrides: dict[str, float] | None = None) -> None:
        self.values: dict[str, float] = {p.name: p.default for p in PARAMS_BY_NAME.values()}
        self.listeners: list = []
        for name, value in (overrides or {}).items():
            self.values[name] = value

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def set(self, name: str, value: float) -> bool:
        if name not in self.values or not math.isfinite(value):
            return False
        self.values[name] = value
        for listener in self.listeners:
            listener(name, value)
        return True


class Commander:
    TAKEOFF_REACHED_M = TAKEOFF_REACHED_M

    def __init__(self, slot: int, sysid: int, params: Params) -> None:
        self.slot = slot
        self.sysid = sysid
        self.params = params
        self.armed = False
        self.mode = FlightMode.AUTO_LOITER
        self.terminated = False
        self.landed = True
        self.took_off = False
        self.landed_state = LandedState.ON_GROUND
        self.arm_t = 0.0
        self._landed_since: float | None = 0.0
        self._near_ground_since: float | None = 0.0
        self.home_ned = np.zeros(3)
        self.home_set = False
        self.hold_ned = np.zeros(3)
        self.hold_yaw = 0.0
        self.takeoff_z = 0.0
        self.rtl_phase = 0
        self.setpoint: OffboardSetpoint | None = None
        self._sp_times: deque[float] = deque(maxlen=3)
        self.gcs_last_hb: float | None = None
        self.dll_active = False
        self.geofence_active = False
        self.fence: geofence.Fence | None = None       # the uploaded FENCE plan, in local NED
        self._fence_next_t = 0.0
        self.mission_legs: list[Leg] | None = None     # set by the surface from the MISSION plan
        self.mission_run: MissionRun | None = None
        self.mission_reached: list[int] = []           # items reached, for MISSION_ITEM_REACHED
        self.orbit: Orbit | None = None
        self.orbit_radial_i = 0.0                      # Orbit: integrated radial error (navigator)
        self.orbit_speed_i = 0.0                       # Orbit: integrated speed error along the circle
        self.rally_ned: list[np.ndarray] = []          # the RALLY plan's points, local NED (set by the surface)
        self.rtl_dest_ned = np.zeros(3)                # where RTL goes: home or the nearest rally point
        self.cruise_speed_m_s = 0.0                    # the waypoint cruise profile's current speed
        self.events: list[str] = []      # failsafe log, for tests and STATUSTEXT later
        self.attitude_sp: tuple[float, float, float] | None = None  # offboard attitude flown this step
        self.follow = FollowTarget()     # Follow-Me: the target heard in FOLLOW_TARGET (vehicles/follow.py)

    # ---- inputs -------------------------------------------------------------------------
    def on_setpoint(self, sp: OffboardSetpoint, t: float) -> None:
        self.setpoint = sp
        self._sp_times.append(t)

    def on_gcs_heartbeat(self, t: float) -> None:
        self.gcs_last_hb = t
        self.dll_active = False

    def offboard_stream_ok(self, t: float) -> bool:
        """Setpoints arrive above OFFBOARD_MIN_RATE_HZ: the newest is younger than one period,
        and so is the gap before it (one fresh setpoint is enough to start, as PX4 and MAVSDK's
        "set a setpoint, then start" sequence expect)."""
        times = self._sp_times
        period = 1.0 / OFFBOARD_MIN_RATE_HZ
        if not times or t - times[-1] >= period:
            return False
        return len(times) < 2 or times[-1] - times[-2] < period

    # ---- commands -----------------------------------------------------------------------
    def arm(self, t: float, pos, yaw: float) -> MavResult:
        if self.terminated:
            return MavResult.DENIED
        if self.armed:
            return MavResult.ACCEPTED
        if self.mode in (FlightMode.AUTO_LAND, FlightMode.AUTO_RTL, FlightMode.AUTO_FOLLOW_TARGET):
            return MavResult.DENIED  # PX4: Follow-Me "prevents arming" (docs.px4.io, Follow-Me Mode)
        if self.mode == FlightMode.OFFBOARD and not self.offboard_stream_ok(t):
            return MavResult.DENIED
        self.armed = True
        self.arm_t = t
        self.took_off = False
        self._landed_since = t
        self.home_ned = np.array(pos, dtype=float)
        self.home_set = True
        self.enter_hold(pos, yaw)
        return MavResult.ACCEPTED

    def disarm(self, force: bool) -> MavResult:
        if not self.armed:
            return MavResult.ACCEPTED
        if not self.landed and not force:
            return MavResult.DENIED
        self._disarm("command")
        return MavResult.ACCEPTED

    def _disarm(self, why: str) -> None:
        self.armed = False
        self.events.append(f"disarmed: {why}")

    def set_mode(self, mode: FlightMode, t: float, pos, yaw: float) -> MavResult:
        if self.terminated:
            return MavResult.DENIED
        if mode == self.mode:
            return MavResult.ACCEPTED
        if mode == FlightMode.OFFBOARD:
            if not self.offboard_stream_ok(t):
                return MavResult.TEMPORARILY_REJECTED
        elif mode == FlightMode.AUTO_TAKEOFF:
            return self.takeoff(math.nan, pos, yaw, t)
        elif mode == FlightMode.AUTO_LAND:
            return self.land(pos, yaw)
        elif mode == FlightMode.AUTO_RTL:
            return self.rtl(pos, yaw)
        elif mode == FlightMode.AUTO_MISSION:
            return self.start_mission(None, pos, yaw)
        elif mode == FlightMode.POSCTL_ORBIT:
            self.orbit = None            # switched to without DO_ORBIT: sit idle (hold), as PX4
        elif mode == FlightMode.AUTO_FOLLOW_TARGET:
            self.follow.offset_angle_rad = None  # PX4 starts where the vehicle stands (no jump)
        elif mode not in (FlightMode.AUTO_LOITER, FlightMode.POSCTL):
            return MavResult.UNSUPPORTED
        self.enter_hold(pos, yaw)
        self.mode = mode
        return MavResult.ACCEPTED

    def takeoff(self, alt_amsl: float, pos, yaw: float, t: float, home_alt_amsl: float = math.nan) -> MavResult:
        if self.terminated or not self.armed:
            return MavResult.DENIED
        if math.isfinite(alt_amsl) and math.isfinite(home_alt_amsl) and alt_amsl > home_alt_amsl:
            height = alt_amsl - home_alt_amsl
        else:
            height = float(self.params["MIS_TAKEOFF_ALT"])
        self.takeoff_z = self.home_ned[2] - height
        self.enter_hold(pos, yaw)
        self.mode = FlightMode.AUTO_TAKEOFF
        return MavResult.ACCEPTED

    def reposition(self, target_ned, yaw_rad: float, pos, yaw: float) -> MavResult:
        """DO_REPOSITION: hold at a new point (NaN components: keep the current one)."""
        if self.terminated or not self.armed or self.landed:
            return MavResult.DENIED
        hold = np.where(np.isnan(target_ned), pos, target_ned)
        if self.fence_breached(hold):
            # PX4: commander ACKs it and switches to Hold; navigator keeps the current position and
            # says "Reposition is outside geofence" (navigator_main.cpp)
            self.enter_hold(pos, yaw)
            self.mode = FlightMode.AUTO_LOITER
            self.events.append("Reposition is outside geofence")
            return MavResult.ACCEPTED
        self.enter_hold(hold, yaw if math.isnan(yaw_rad) else yaw_rad)
        self.mode = FlightMode.AUTO_LOITER
        return MavResult.ACCEPTED

    def start_mission(self, first_index: int | None, pos, yaw: float) -> MavResult:
        """AUTO.MISSION from ``first_index`` (None: where the mission stood); refused without a
        mission, as PX4 refuses the mode."""
        if self.terminated or not self.mission_legs:
            return MavResult.DENIED
        if first_index is None:
            first_index = self.mission_run.index if self.mission_run and not self.mission_run.finished else 0
        self.mission_run = MissionRun(self.mission_legs, first_index)
        self.enter_hold(pos, yaw)
        self.mode = FlightMode.AUTO_MISSION
        return MavResult.ACCEPTED

    def start_orbit(self, orbit: Orbit, pos, yaw: float) -> MavResult:
        """DO_ORBIT: PX4's Orbit mode, only for a vehicle in the air."""
        if self.terminated or not self.armed or self.landed:
            return MavResult.DENIED
        self.orbit = orbit
        self.orbit_radial_i = self.orbit_speed_i = 0.0
        self.enter_hold(pos, yaw)
        self.mode = FlightMode.POSCTL_ORBIT
        return MavResult.ACCEPTED

    def land(self, pos, yaw: float) -> MavResult:
        if self.terminated:
            return MavResult.DENIED
        self.enter_hold(pos, yaw)
        self.mode = FlightMode.AUTO_LAND
        return MavResult.ACCEPTED

    def rtl(self, pos, yaw: float) -> MavResult:
        if self.terminated or not self.home_set:
            return MavResult.DENIED
        self.enter_hold(pos, yaw)
        self.rtl_phase = 0
        self.cruise_speed_m_s = 0.0  # the return leg starts from the climb, at rest horizontally
        self.rtl_dest_ned = navigator.rtl_destination(self.home_ned, self.rally_ned, pos)
        self.mode = FlightMode.AUTO_RTL
        return MavResult.ACCEPTED

    def terminate(self) -> MavResult:
        self.terminated = True
        self.armed = False
        self.mode = FlightMode.TERMINATION
        self.events.append("flight termination")
        return MavResult.ACCEPTED

    def enter_hold(self, pos, yaw: float) -> None:
        self.hold_ned = np.array(pos, dtype=float)
        self.hold_yaw = float(yaw)

    # ---- failsafes ----------------------------------------------------------------------
    def _failsafe(self, action: str, why: str, pos, yaw: float) -> None:
        self.events.append(f"{why}: {action}")
        log.warning("vehicle %d: failsafe: %s: %s", self.sysid, why, action)
        if action == "hold":
            self.enter_hold(pos, yaw)
            self.mode = FlightMode.AUTO_LOITER
        elif action == "land":
            self.land(pos, yaw)
        elif action == "rtl":
            if self.rtl(pos, yaw) != MavResult.ACCEPTED:
                self.land(pos, yaw)
        elif action == "terminate":
            self.terminate()
        elif action == "disarm":
            self._disarm(why)

    def fence_breached(self, pos) -> bool:
        p = self.params
        if self.fence is not None and not geofence.inside(self.fence, float(pos[0]), float(pos[1])):
            return True
        return self.home_set and geofence.limits_breached(pos, self.home_ned, float(p["GF_MAX_HOR_DIST"]),
                                                          float(p["GF_MAX_VER_DIST"]))

    def _check_geofence(self, pos, yaw: float) -> None:
        """GF_ACTION once per breach (PX4: 0 none, 1 warning, 2 hold, 3 return, 4 terminate, 5 land)."""
        breach = self.fence_breached(pos)
        if breach and not self.geofence_active:
            self.geofence_active = True
            action = int(self.params["GF_ACTION"])
            if action == GeofenceAction.WARNING:
                self.events.append("geofence violated")
            name = {GeofenceAction.HOLD: "hold", GeofenceAction.RETURN: "rtl",
                    GeofenceAction.TERMINATE: "terminate", GeofenceAction.LAND: "land"}.get(action)
            if name:
                self._failsafe(name, "geofence", pos, yaw)
        elif not breach:
            self.geofence_active = False

    # ---- the periodic update ------------------------------------------------------------
    def update(self, t: float, pos, vel, yaw: float, agl: float, home_alt_amsl: float) -> tuple:
        """Returns (motor, pos_sp(3), vel_ff(3), yaw_sp, yawrate_sp, z_up_limit): the land detector,
        then the failsafes, then what the mode flies (``vehicles.navigator``)."""
        self._detect_landing(t, vel, agl)
        if self.armed and not self.terminated:
            self._failsafes(t, pos, yaw)
        if not self.armed or self.terminated:
            self.landed_state = LandedState.ON_GROUND if self.landed else LandedState.IN_AIR
            return MotorState.OFF, NAN3, NAN3, yaw, math.nan, math.inf
        sp = navigator.setpoint(self, t, pos, vel, yaw)
        self.attitude_sp = self.setpoint.attitude if (
            self.mode == FlightMode.OFFBOARD and self.setpoint is not None) else None
        if self.landed and not sp.wants_up:
            self.landed_state = LandedState.ON_GROUND
            return MotorState.IDLE, sp.pos_sp, sp.vel_ff, sp.yaw_sp, sp.yawrate_sp, sp.z_up
        self.landed_state = self._landed_state_in_air(sp)
        return MotorState.FLY, sp.pos_sp, sp.vel_ff, sp.yaw_sp, sp.yawrate_sp, sp.z_up

    def _detect_landing(self, t: float, vel, agl: float) -> None:
        """PX4's land detector, reduced: near the ground, slow, for LANDED_HOLD_S."""
        near_ground = agl < LANDED_AGL_M and abs(vel[2]) < LANDED_SPEED_M_S and math.hypot(vel[0], vel[1]) < 1.0
        if near_ground:
            if self._near_ground_since is None:
                self._near_ground_since = t
        else:
            self._near_ground_since = None
        was_landed = self.landed
        self.landed = near_ground and (t - self._near_ground_since) >= LANDED_HOLD_S if near_ground else False
        if self.landed and not was_landed:
            self._landed_since = t
        if agl > TOOK_OFF_AGL_M and self.armed:
            self.took_off = True

    def _failsafes(self, t: float, pos, yaw: float) -> None:
        """Offboard loss (COM_OBL_RC_ACT), data-link loss (NAV_DLL_ACT), the geofence (GF_ACTION)
        and the auto-disarms (COM_DISARM_LAND / COM_DISARM_PRFLT)."""
        p = self.params
        if self.mode == FlightMode.OFFBOARD and (
                not self._sp_times or t - self._sp_times[-1] > float(p["COM_OF_LOSS_T"])):
            action = {OffboardLossAction.RETURN: "rtl", OffboardLossAction.LAND: "land",
                      OffboardLossAction.TERMINATE: "terminate", OffboardLossAction.DISARM: "disarm",
                      }.get(int(p["COM_OBL_RC_ACT"]), "hold")
            self._failsafe(action, "offboard loss", pos, yaw)
        if (self.gcs_last_hb is not None and not self.dll_active and not self.landed
                and t - self.gcs_last_hb > float(p["COM_DL_LOSS_T"])):
            self.dll_active = True
            action = {DllAction.HOLD: "hold", DllAction.RETURN: "rtl", DllAction.LAND: "land",
                      DllAction.TERMINATE: "terminate", DllAction.DISARM: "disarm"}.get(int(p["NAV_DLL_ACT"]))
            if action:
                self._failsafe(action, "data link loss", pos, yaw)
        if t >= self._fence_next_t:  # the uploaded fence and GF_MAX_HOR_DIST / GF_MAX_VER_DIST from home
            self._fence_next_t = t + FENCE_CHECK_PERIOD_S
            self._check_geofence(pos, yaw)
        if self.armed and self.landed and self._landed_since is not None:
            if self.took_off:
                limit, since = float(p["COM_DISARM_LAND"]), self._landed_since
            else:
                limit, since = float(p["COM_DISARM_PRFLT"]), max(self._landed_since, self.arm_t)
            if limit > 0 and t - since > limit and self.mode != FlightMode.AUTO_TAKEOFF:
                self._disarm("auto-disarm after landing" if self.took_off else "auto-disarm, no take-off")

    def _landed_state_in_air(self, sp: navigator.ModeSetpoint) -> LandedState:
        mode = self.mode
        if self.landed:
            return LandedState.TAKEOFF
        if mode == FlightMode.AUTO_LAND or (mode == FlightMode.AUTO_RTL and self.rtl_phase == 2) or (
                mode == FlightMode.AUTO_MISSION and math.isnan(sp.pos_sp[2])):
            return LandedState.LANDING
        if mode == FlightMode.AUTO_TAKEOFF:
            return LandedState.TAKEOFF
        return LandedState.IN_AIR
