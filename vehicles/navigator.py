"""What each flight mode flies, once per outer-loop period: PX4's navigator and flight tasks,
reduced to position/velocity/yaw setpoints for the vectorised controller (NaN: not controlled).

    sp = setpoint(commander, t, pos, vel, yaw)     # ModeSetpoint(pos_sp, vel_ff, yaw_sp, ...)

The commander owns the modes, the failsafes and the land detector; this module owns the
guidance of each mode, including the parts where PX4's behaviour needs more than a fixed point:
- RTL (docs.px4.io "Return Mode (Multicopter)", RTL_TYPE=0): climb to RTL_RETURN_ALT, fly (at
  MPC_XY_CRUISE with MPC_ACC_HOR, as the navigator's default cruising speed) to the
  nearest of home and the rally points, land there;
- mission waypoints (docs.px4.io "Mission Mode (Multicopter)", MPC_XY_CRUISE, MPC_ACC_HOR): flown
  at the cruise speed, accelerating and braking at no more than MPC_ACC_HOR, the item accepted
  within its acceptance radius (param2 when > 0, else NAV_ACC_RAD);
- Orbit (docs.px4.io "Orbit (Multicopter)"): on its radius, the centripetal acceleration fed
  forward as an inward velocity for the velocity loop, plus slow integrators of the radial error
  and of the speed along the circle (what the velocity loop's lag leaves).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from px4_contract import PARAMS_BY_NAME, FlightMode
import vehicles.follow as follow
from vehicles.mav_enums import MavResult
from vehicles.mission_exec import LegKind, orbit_setpoint

# a vehicles.commander.Commander: not imported, since the commander imports this module (the
# vehicles package has no import circles, tests/unit/test_import_rules.py)
Commander = Any

NAN3 = np.full(3, math.nan)
NAN3.flags.writeable = False
RTL_ARRIVED_M = 1.0  # horizontal distance to the RTL destination at which the descent begins
RTL_CLIMB_DONE_M = 0.5
ORBIT_RADIAL_KI = 0.4  # 1/s: the radial error integrator (what the feed-forward leaves)
ORBIT_RADIAL_I_MAX_M = 1.0
ORBIT_SPEED_I_MAX_M_S = 1.0
WAYPOINT_CAPTURE_M = 0.5  # within this of a waypoint, hold it by position (the cruise profile hands over)
OUTER_DT_S = 0.02  # the commander runs at the 50 Hz outer-loop rate


class ModeSetpoint(NamedTuple):
    pos_sp: np.ndarray
    vel_ff: np.ndarray
    yaw_sp: float
    yawrate_sp: float = math.nan
    z_up: float = math.inf  # climb-rate limit (take-off speed)
    wants_up: bool = False  # the mode wants to leave the ground


def setpoint(c: Commander, t: float, pos, vel, yaw: float) -> ModeSetpoint:
    mode = c.mode
    if mode == FlightMode.AUTO_TAKEOFF:
        return _takeoff(c, pos)
    if mode in (FlightMode.AUTO_LOITER, FlightMode.POSCTL):
        return ModeSetpoint(c.hold_ned, NAN3, c.hold_yaw)
    if mode == FlightMode.AUTO_LAND:
        return ModeSetpoint(np.array([c.hold_ned[0], c.hold_ned[1], math.nan]), _descent(c), c.hold_yaw)
    if mode == FlightMode.AUTO_RTL:
        return _rtl(c, pos)
    if mode == FlightMode.AUTO_MISSION and c.mission_run is not None:
        return _mission(c, t, pos, vel, yaw)
    if mode == FlightMode.POSCTL_ORBIT:
        return _orbit(c, pos, vel, yaw)
    if mode == FlightMode.AUTO_FOLLOW_TARGET:
        return _follow(c, t, pos, yaw)
    if mode == FlightMode.OFFBOARD and c.setpoint is not None:
        return _offboard(c, pos)
    return ModeSetpoint(NAN3, NAN3, c.hold_yaw)


def _descent(c: Commander) -> np.ndarray:
    return np.array([0.0, 0.0, float(c.params["MPC_LAND_SPEED"])])


def _takeoff(c: Commander, pos) -> ModeSetpoint:
    pos_sp = np.array([c.hold_ned[0], c.hold_ned[1], c.takeoff_z])
    yaw_sp = c.hold_yaw
    if abs(pos[2] - c.takeoff_z) < c.TAKEOFF_REACHED_M:
        c.enter_hold(pos_sp, yaw_sp)
        c.mode = FlightMode.AUTO_LOITER
    return ModeSetpoint(pos_sp, NAN3, yaw_sp, z_up=float(c.params["MPC_TKO_SPEED"]), wants_up=True)


def rtl_destination(home_ned: np.ndarray, rally_ned: list[np.ndarray], pos) -> np.ndarray:
    """RTL_TYPE=0: the nearest (horizontally) of home and the rally points."""
    best = home_ned
    d_best = math.hypot(pos[0] - home_ned[0], pos[1] - home_ned[1])
    for r in rally_ned:
        d = math.hypot(pos[0] - r[0], pos[1] - r[1])
        if d < d_best:
            best, d_best = r, d
    return best


def _rtl(c: Commander, pos) -> ModeSetpoint:
    dest = c.rtl_dest_ned
    return_z = min(c.home_ned[2] - float(c.params["RTL_RETURN_ALT"]), c.hold_ned[2])
    pos_sp, vel_ff, wants_up = NAN3, NAN3, False
    if c.rtl_phase == 0:  # climb
        pos_sp = np.array([c.hold_ned[0], c.hold_ned[1], return_z])
        wants_up = True
        if abs(pos[2] - return_z) < RTL_CLIMB_DONE_M:
            c.rtl_phase = 1
    if c.rtl_phase == 1:  # return, at the cruise speed as PX4's navigator flies it (no mission speed: MPC_XY_CRUISE)
        pos_sp = np.array([dest[0], dest[1], return_z])
        horizontal = math.hypot(pos[0] - dest[0], pos[1] - dest[1])
        if horizontal < RTL_ARRIVED_M:
            c.rtl_phase = 2
        elif horizontal > WAYPOINT_CAPTURE_M:
            cruise, acc = cruise_limits(c)
            v2, c.cruise_speed_m_s = cruise_velocity(pos, dest, c.cruise_speed_m_s, cruise, acc, OUTER_DT_S)
            vel_ff = np.array([v2[0], v2[1], 0.0])
            pos_sp = np.array([math.nan, math.nan, return_z])
    if c.rtl_phase == 2:  # land at the destination
        pos_sp = np.array([dest[0], dest[1], math.nan])
        vel_ff = _descent(c)
    return ModeSetpoint(pos_sp, vel_ff, c.hold_yaw, wants_up=wants_up)


def param_within_range(c: Commander, name: str) -> float:
    """A parameter as the flight task may use it: PARAM_SET takes any finite value (as PX4's does;
    the range is metadata for ground stations), so a speed or acceleration is kept within its
    documented range where a hostile value would break the arithmetic (sqrt of a negative)."""
    spec = PARAMS_BY_NAME[name]
    return min(max(float(c.params[name]), spec.min_value), spec.max_value)


def cruise_limits(c: Commander, cruise_m_s: float | None = None) -> tuple[float, float]:
    """(cruise speed, horizontal acceleration) of an auto leg: ``cruise_m_s`` (a mission's
    DO_CHANGE_SPEED) or MPC_XY_CRUISE, never above MPC_XY_VEL_MAX; MPC_ACC_HOR."""
    cruise = min(cruise_m_s or param_within_range(c, "MPC_XY_CRUISE"), param_within_range(c, "MPC_XY_VEL_MAX"))
    return max(cruise, 0.0), param_within_range(c, "MPC_ACC_HOR")


def cruise_velocity(pos, target, speed_before: float, cruise_m_s: float, acc_m_s2: float, dt_s: float
                    ) -> tuple[np.ndarray, float]:
    """Horizontal velocity toward ``target``: at most the cruise speed, speeding up by at most
    ``acc_m_s2 * dt_s`` per step and slow enough to stop at the target at ``acc_m_s2``
    (v = sqrt(2 a d)). Returns (vel (2,), speed)."""
    dn, de = float(target[0] - pos[0]), float(target[1] - pos[1])
    dist = math.hypot(dn, de)
    if dist < 1e-6:
        return np.zeros(2), 0.0
    speed = min(cruise_m_s, speed_before + acc_m_s2 * dt_s, math.sqrt(2.0 * acc_m_s2 * dist))
    return np.array([dn, de]) * (speed / dist), speed


def _mission(c: Commander, t: float, pos, vel, yaw: float) -> ModeSetpoint:
    """One step of AUTO.MISSION; RTL items hand over to RTL and the end of the mission to hold, as
    PX4's navigator does."""
    run = c.mission_run
    guidance, reached = run.step(t, pos, c.landed)
    c.mission_reached.extend(reached)
    if guidance.rtl:
        if c.rtl(pos, yaw) != MavResult.ACCEPTED:
            c.land(pos, yaw)
        return ModeSetpoint(c.hold_ned, NAN3, c.hold_yaw)
    if guidance.kind is None:
        c.enter_hold(pos if c.landed else guidance.pos_sp_ned, yaw)
        c.mode = FlightMode.AUTO_LOITER
        c.events.append("mission finished")
        return ModeSetpoint(c.hold_ned, NAN3, c.hold_yaw)
    pos_sp = guidance.pos_sp_ned
    vel_ff = NAN3
    if guidance.descend:
        pos_sp = np.array([pos_sp[0], pos_sp[1], math.nan])
        vel_ff = _descent(c)
    elif guidance.kind == LegKind.WAYPOINT:
        horizontal = math.hypot(pos[0] - pos_sp[0], pos[1] - pos_sp[1])
        if horizontal > WAYPOINT_CAPTURE_M:  # the cruise profile, altitude held by position
            cruise, acc = cruise_limits(c, run.cruise_m_s)
            v2, c.cruise_speed_m_s = cruise_velocity(pos, pos_sp, c.cruise_speed_m_s, cruise, acc, OUTER_DT_S)
            vel_ff = np.array([v2[0], v2[1], 0.0])
            pos_sp = np.array([math.nan, math.nan, pos_sp[2]])
        else:
            c.cruise_speed_m_s = math.hypot(vel[0], vel[1])
    wants_up = bool(math.isfinite(pos_sp[2]) and pos_sp[2] < pos[2] - 0.2)
    if guidance.kind == LegKind.TAKEOFF:
        c.hold_ned = np.array(pos_sp, dtype=float)
    return ModeSetpoint(pos_sp, vel_ff, c.hold_yaw, wants_up=wants_up)


def _orbit(c: Commander, pos, vel, yaw: float) -> ModeSetpoint:
    if c.orbit is None:
        return ModeSetpoint(c.hold_ned, NAN3, c.hold_yaw)
    orbit = c.orbit
    r_cmd = abs(orbit.radius_m) - c.orbit_radial_i
    pos_sp, vel_ff, yaw_sp = orbit_setpoint(orbit, pos, yaw, radius_m=r_cmd)
    cn, ce = orbit.center_ne
    dn, de = pos[0] - cn, pos[1] - ce
    r_now = math.hypot(dn, de)
    if r_now > 1e-6 and orbit.speed_m_s > 0:
        radial = np.array([dn / r_now, de / r_now, 0.0])
        tangent = vel_ff / orbit.speed_m_s
        # the velocity loop's P term turns an inward velocity error into the centripetal
        # acceleration v^2/r the circle needs: feed it forward
        inward = orbit.speed_m_s ** 2 / abs(orbit.radius_m) / float(c.params["MPC_XY_VEL_P_ACC"])
        vel_ff = tangent * (orbit.speed_m_s - c.orbit_speed_i) - inward * radial
        if abs(r_now - abs(orbit.radius_m)) < 2.0:  # on the circle: integrate what the feed-forward leaves
            c.orbit_radial_i = float(np.clip(c.orbit_radial_i + ORBIT_RADIAL_KI * (r_now - abs(orbit.radius_m))
                                             * OUTER_DT_S, -ORBIT_RADIAL_I_MAX_M, ORBIT_RADIAL_I_MAX_M))
            speed_err = float(np.dot(vel[:2], tangent[:2])) - orbit.speed_m_s  # along the circle
            c.orbit_speed_i = float(np.clip(c.orbit_speed_i + ORBIT_RADIAL_KI * speed_err * OUTER_DT_S,
                                            -ORBIT_SPEED_I_MAX_M_S, ORBIT_SPEED_I_MAX_M_S))
    c.hold_yaw = yaw_sp
    return ModeSetpoint(pos_sp, vel_ff, yaw_sp)


def _follow(c: Commander, t: float, pos, yaw: float) -> ModeSetpoint:
    p = c.params
    cfg = follow.FollowConfig(float(p["FLW_TGT_HT"]), float(p["FLW_TGT_DST"]), float(p["FLW_TGT_FA"]),
                              int(p["FLW_TGT_ALT_M"]), float(p["FLW_TGT_MAX_VEL"]))
    pos_sp, vel_ff, yaw_sp = follow.setpoint(c.follow, cfg, t, OUTER_DT_S, pos, yaw, float(c.home_ned[2]))
    c.hold_ned, c.hold_yaw = np.array(pos_sp, dtype=float), yaw_sp  # leaving the mode holds here
    return ModeSetpoint(pos_sp, vel_ff, yaw_sp, wants_up=bool(pos_sp[2] < pos[2] - 0.2))


def _offboard(c: Commander, pos) -> ModeSetpoint:
    sp = c.setpoint
    if sp.attitude is not None:  # SET_ATTITUDE_TARGET: the fleet flies roll, pitch and thrust as given
        c.hold_yaw = sp.yaw_rad
        return ModeSetpoint(NAN3, NAN3, sp.yaw_rad, wants_up=sp.attitude[2] > float(c.params["MPC_THR_HOVER"]) * 0.5)
    pos_sp, vel_ff = sp.pos_ned, sp.vel_ned
    yaw_sp, yawrate_sp = c.hold_yaw, math.nan
    if math.isfinite(sp.yaw_rad):
        yaw_sp = sp.yaw_rad
        c.hold_yaw = yaw_sp
    elif math.isfinite(sp.yawrate_rad_s):
        yawrate_sp = sp.yawrate_rad_s
    wants_up = bool((math.isfinite(pos_sp[2]) and pos_sp[2] < pos[2] - 0.2) or (
        math.isfinite(vel_ff[2]) and vel_ff[2] < -0.1))
    return ModeSetpoint(pos_sp, vel_ff, yaw_sp, yawrate_sp, wants_up=wants_up)
