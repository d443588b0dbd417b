"""PX4's Follow-Me mode (AUTO.FOLLOW_TARGET) for multicopters, as a small pure state machine.

PX4 user guide, "Follow-Me Mode (Multicopter)" (docs.px4.io/main/en/flight_modes_mc/follow_me):
the vehicle holds position and altitude relative to a target that broadcasts its position in the
FOLLOW_TARGET MAVLink message; by default from directly behind it, 8 m away and 8 m above home;
it yaws to face the target; the mode cannot be armed into. The parameters and their defaults are
PX4's (``src/modules/flight_mode_manager/tasks/FollowTarget/follow_target_params.c``): FLW_TGT_HT
(height, 8 m), FLW_TGT_DST (distance, 8 m), FLW_TGT_FA (follow angle, 180°: behind; 0 in front,
clockwise positive, relative to the target's course), FLW_TGT_RS (responsiveness 0.1: lower is
more responsive), FLW_TGT_ALT_M (0: constant altitude above home, 2: track the target's altitude;
1, terrain, is flown as 0 here: the ground is flat) and FLW_TGT_MAX_VEL (5 m/s, the tangential
speed at which the vehicle circles round the target to a new follow angle). What the vehicle does
is the shape of PX4's FlightTaskAutoFollowTarget: hold position until a target is heard, climb to
the follow height before moving horizontally, keep the offset in the direction the target moves
(its course is kept while it stands still), feed the target's velocity forward, face the target.

Stand-ins, not PX4's code: the target estimator is one exponential blend per FOLLOW_TARGET
(estimate = RS · predicted + (1 − RS) · measured), the velocity is the measured one when the
message carries it (est_capabilities bit 1) else the blend of the differences between
consecutive *measured* positions (a location sent again gives 0, so a target standing still keeps
its course), and the target is lost (hold) after TARGET_TIMEOUT_S without a message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

TARGET_TIMEOUT_S = 3.0  # no FOLLOW_TARGET for this long: the target is lost, hold position
MIN_SPEED_FOR_COURSE_M_S = 0.5  # below it the target's course is kept (PX4: MINIMUM_SPEED_FOR_HEADING_CHANGE)
ALT_ACCEPTANCE_M = 3.0  # farther than this from the follow height: climb first (PX4: ALT_ACCEPTANCE_THRESHOLD)
MIN_DISTANCE_FOR_YAW_M = 1.0  # closer than this to the target: keep the heading
EST_VEL = 2  # FOLLOW_TARGET.est_capabilities: bit 1, the velocity is valid


@dataclass
class FollowTarget:
    """The vehicle's estimate of the target, in its local NED."""

    pos_ned: np.ndarray | None = None
    vel_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    heard_s: float = -math.inf
    course_rad: float | None = None  # the target's last course (None: never seen it move)
    measured_ned: np.ndarray | None = None  # the last position the target sent (not the estimate)
    offset_angle_rad: float | None = None  # where the vehicle stands round the target, from north

    def measure(self, t_s: float, pos_ned: np.ndarray, vel_ned: np.ndarray | None, responsiveness: float) -> None:
        """One FOLLOW_TARGET: blend it into the estimate (``vel_ned`` None: not given)."""
        rs = min(max(float(responsiveness), 0.0), 1.0)
        pos = np.array(pos_ned, dtype=float)
        if self.pos_ned is None or self.measured_ned is None or t_s - self.heard_s > TARGET_TIMEOUT_S:
            self.pos_ned, self.vel_ned = pos.copy(), np.zeros(3)
        else:
            dt = max(t_s - self.heard_s, 1e-3)
            predicted = self.pos_ned + self.vel_ned * dt
            # from the last measurement, not the estimate: the estimate lags a jump by RS of the
            # way, and a location sent again would then get a residual velocity that swings sign
            # and, at a short interval, passes MIN_SPEED_FOR_COURSE_M_S the wrong way (F22)
            measured_vel = vel_ned if vel_ned is not None else (pos - self.measured_ned) / dt
            self.pos_ned = rs * predicted + (1.0 - rs) * pos
            self.vel_ned = rs * self.vel_ned + (1.0 - rs) * np.asarray(measured_vel, dtype=float)
        self.measured_ned = pos
        self.heard_s = t_s
        speed = math.hypot(self.vel_ned[0], self.vel_ned[1])
        if speed > MIN_SPEED_FOR_COURSE_M_S:
            self.course_rad = math.atan2(self.vel_ned[1], self.vel_ned[0])

    def valid(self, t_s: float) -> bool:
        return self.pos_ned is not None and t_s - self.heard_s <= TARGET_TIMEOUT_S


@dataclass(frozen=True, slots=True)
class FollowConfig:
    height_m: float
    distance_m: float
    angle_deg: float
    altitude_mode: int
    max_tangential_m_s: float


def setpoint(target: FollowTarget, cfg: FollowConfig, t_s: float, dt_s: float, pos_ned, yaw_rad: float,
             home_down_m: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(pos_sp (3,), vel_ff (3,), yaw_sp) for one step; NaN position components: not controlled."""
    nan3 = np.full(3, math.nan)
    if not target.valid(t_s):  # no target (yet, or lost): stay where it is
        return np.array(pos_ned, dtype=float), nan3, yaw_rad
    tpos = target.pos_ned + target.vel_ned * (t_s - target.heard_s)  # predicted to now
    if cfg.altitude_mode == 2:
        z_sp = tpos[2] - cfg.height_m
    else:
        z_sp = min(float(pos_ned[2]), home_down_m - cfg.height_m)  # at least the height above home
    dn, de = float(pos_ned[0] - tpos[0]), float(pos_ned[1] - tpos[1])
    if target.offset_angle_rad is None:  # start on the line the vehicle is on (no jump round the target)
        target.offset_angle_rad = math.atan2(de, dn) if math.hypot(dn, de) > 1e-3 else math.pi
    if target.course_rad is not None:  # offset = the target's course turned by the follow angle
        wanted = target.course_rad + math.radians(cfg.angle_deg)
        err = math.atan2(math.sin(wanted - target.offset_angle_rad), math.cos(wanted - target.offset_angle_rad))
        step = cfg.max_tangential_m_s / max(cfg.distance_m, 1.0) * dt_s
        target.offset_angle_rad += max(-step, min(step, err))
    a = target.offset_angle_rad
    desired = np.array([tpos[0] + cfg.distance_m * math.cos(a), tpos[1] + cfg.distance_m * math.sin(a), z_sp])
    yaw_sp = math.atan2(-de, -dn) if math.hypot(dn, de) > MIN_DISTANCE_FOR_YAW_M else yaw_rad
    if abs(float(pos_ned[2]) - z_sp) > ALT_ACCEPTANCE_M:  # climb to the follow height first
        return np.array([pos_ned[0], pos_ned[1], z_sp]), nan3, yaw_sp
    moving = math.hypot(target.vel_ned[0], target.vel_ned[1]) > MIN_SPEED_FOR_COURSE_M_S
    vel_ff = np.array([target.vel_ned[0], target.vel_ned[1], 0.0]) if moving else nan3
    return desired, vel_ff, yaw_sp
