"""A PX4-like multicopter position/velocity controller, vectorised over the fleet.

The shape follows PX4's ``mc_pos_control`` (PositionControl.cpp): a P position loop gives a
velocity setpoint (NaN components of the position setpoint are not controlled), limited by
MPC_XY_VEL_MAX / MPC_Z_VEL_MAX_UP / MPC_Z_VEL_MAX_DN; a PID velocity loop gives an acceleration;
the acceleration becomes a thrust vector with the hover thrust MPC_THR_HOVER, tilted at most
MPC_TILTMAX_AIR, with vertical thrust taking priority when the vector saturates. The thrust
vector and the yaw setpoint give the attitude setpoint (PX4's ``bodyzToAttitude``).

Everything here is pure numpy on arrays of shape (N, ...): one call controls every vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

G_M_S2 = 9.80665
THRUST_MIN = 0.08
THRUST_MAX = 1.0


class ControlGains:
    """Per-vehicle controller parameters, written from PX4 params: one (N, 12) matrix whose
    columns are exposed as named (N,) views (``gains.xy_vel_max[slot] = 8.0`` writes through)."""

    COLUMNS = ("xy_vel_max", "z_vel_max_up", "z_vel_max_dn", "tilt_max_rad", "xy_vel_p", "xy_vel_i",
               "xy_vel_d", "z_vel_p", "z_vel_i", "xy_p", "z_p", "hover_thrust")
    DEFAULTS = (12.0, 3.0, 1.5, np.radians(45.0), 1.8, 0.4, 0.2, 4.0, 2.0, 0.95, 1.0, 0.5)

    def __init__(self, n: int) -> None:
        self.n = n
        self.matrix = np.tile(np.array(self.DEFAULTS, dtype=float), (n, 1))

    def __getattr__(self, name: str) -> np.ndarray:
        if name in ControlGains.COLUMNS:
            return self.matrix[:, ControlGains.COLUMNS.index(name)]
        raise AttributeError(name)


@dataclass(eq=False)
class ControlState:
    """Integrators and filters carried between control steps."""

    n: int
    vel_int: np.ndarray = field(init=False)
    vel_prev: np.ndarray = field(init=False)
    vel_dot: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.vel_int = np.zeros((self.n, 3))
        self.vel_prev = np.zeros((self.n, 3))
        self.vel_dot = np.zeros((self.n, 3))

    def reset(self, mask: np.ndarray) -> None:
        self.vel_int[mask] = 0.0
        self.vel_dot[mask] = 0.0


def velocity_setpoint(gains: ControlGains, pos_ned, pos_sp_ned, vel_ff_ned, z_up_limit) -> np.ndarray:
    """Position P loop plus feed-forward, limited: the velocity setpoint (N, 3)."""
    gain = np.stack([gains.xy_p, gains.xy_p, gains.z_p], axis=1)
    pos_term = np.where(np.isnan(pos_sp_ned), 0.0, gain * (pos_sp_ned - pos_ned))
    vel_sp = np.nan_to_num(vel_ff_ned, nan=0.0) + np.nan_to_num(pos_term, nan=0.0)
    xy = np.hypot(vel_sp[:, 0], vel_sp[:, 1])
    scale = np.where(xy > gains.xy_vel_max, gains.xy_vel_max / np.maximum(xy, 1e-9), 1.0)
    vel_sp[:, 0] *= scale
    vel_sp[:, 1] *= scale
    up = np.minimum(gains.z_vel_max_up, z_up_limit)
    vel_sp[:, 2] = np.clip(vel_sp[:, 2], -up, gains.z_vel_max_dn)
    return vel_sp


def thrust_setpoint(gains: ControlGains, state: ControlState, vel_ned, vel_sp_ned, active, dt_s: float):
    """Velocity PID → thrust vector in NED (N, 3), normalised so hover is MPC_THR_HOVER."""
    state.vel_dot = 0.7 * state.vel_dot + 0.3 * (vel_ned - state.vel_prev) / dt_s
    state.vel_prev = vel_ned.copy()
    err = vel_sp_ned - vel_ned
    kp = np.stack([gains.xy_vel_p, gains.xy_vel_p, gains.z_vel_p], axis=1)
    ki = np.stack([gains.xy_vel_i, gains.xy_vel_i, gains.z_vel_i], axis=1)
    kd = np.stack([gains.xy_vel_d, gains.xy_vel_d, np.zeros(gains.n)], axis=1)
    acc = kp * err + state.vel_int - kd * state.vel_dot
    hover = gains.hover_thrust
    # acceleration -> thrust direction (PX4 accelerationControl): gravity along +z
    body_z = np.stack([-acc[:, 0], -acc[:, 1], np.full(gains.n, G_M_S2)], axis=1)
    body_z /= np.linalg.norm(body_z, axis=1, keepdims=True)
    body_z = limit_tilt(body_z, gains.tilt_max_rad)
    thr_z = acc[:, 2] * (hover / G_M_S2) - hover          # negative: up
    collective = np.minimum(thr_z / body_z[:, 2], -THRUST_MIN)
    thr = body_z * collective[:, None]
    # saturation with vertical priority
    thr[:, 2] = np.clip(thr[:, 2], -THRUST_MAX, -THRUST_MIN)
    xy_room = np.sqrt(np.maximum(THRUST_MAX**2 - thr[:, 2] ** 2, 0.0))
    xy = np.hypot(thr[:, 0], thr[:, 1])
    scale = np.where(xy > xy_room, xy_room / np.maximum(xy, 1e-9), 1.0)
    thr[:, 0] *= scale
    thr[:, 1] *= scale
    # integrator with anti-windup: no growth along a saturated axis
    saturated_z = (thr_z <= -THRUST_MAX) & (err[:, 2] < 0) | (thr_z >= -THRUST_MIN) & (err[:, 2] > 0)
    grow = ki * err * dt_s
    grow[saturated_z, 2] = 0.0
    grow[scale < 1.0, :2] = 0.0
    grow[~active] = 0.0
    state.vel_int += grow
    state.vel_int[:, :2] = np.clip(state.vel_int[:, :2], -5.0, 5.0)
    state.vel_int[:, 2] = np.clip(state.vel_int[:, 2], -G_M_S2 * 0.6, G_M_S2 * 0.6)
    return thr


def limit_tilt(body_z: np.ndarray, tilt_max_rad: np.ndarray) -> np.ndarray:
    """Rotate unit vectors (pointing up as -z... here +z = thrust 'up' direction) into the tilt cone."""
    cos_tilt = body_z[:, 2]
    over = cos_tilt < np.cos(tilt_max_rad)
    if not np.any(over):
        return body_z
    out = body_z.copy()
    xy = np.hypot(body_z[over, 0], body_z[over, 1])
    s = np.sin(tilt_max_rad[over])
    out[over, 0] = body_z[over, 0] / xy * s
    out[over, 1] = body_z[over, 1] / xy * s
    out[over, 2] = np.cos(tilt_max_rad[over])
    return out


def thrust_to_attitude(thr_ned: np.ndarray, yaw_sp_rad: np.ndarray):
    """(roll, pitch, yaw, |thrust|) with the body z axis along -thrust (PX4 bodyzToAttitude)."""
    mag = np.linalg.norm(thr_ned, axis=1)
    body_z = -thr_ned / np.maximum(mag, 1e-9)[:, None]   # body z points down, thrust points up
    y_c = np.stack([-np.sin(yaw_sp_rad), np.cos(yaw_sp_rad), np.zeros_like(yaw_sp_rad)], axis=1)
    body_x = np.cross(y_c, body_z)
    body_x /= np.maximum(np.linalg.norm(body_x, axis=1), 1e-9)[:, None]
    body_y = np.cross(body_z, body_x)
    # R = [body_x body_y body_z] as columns; ZYX Euler angles
    roll = np.arctan2(body_y[:, 2], body_z[:, 2])
    pitch = -np.arcsin(np.clip(body_x[:, 2], -1.0, 1.0))
    return roll, pitch, yaw_sp_rad, mag
