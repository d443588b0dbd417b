"""numba kernels for the per-step hot paths: the outer-loop controller and the point model.

They compute exactly what ``control.py`` (the readable numpy reference) computes, one vehicle
at a time in compiled loops, because at 50 Hz with a handful of vehicles numpy's per-call
overhead (~1 ms per step for the whole controller) dominates the arithmetic.
``tests/vehicles/test_kernels.py`` checks kernel against reference on random states.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

G = 9.80665
THRUST_MIN = 0.08
THRUST_MAX = 1.0

# columns of the gains matrix (N, NG)
XY_VEL_MAX, Z_VEL_MAX_UP, Z_VEL_MAX_DN, TILT_MAX, XY_VEL_P, XY_VEL_I, XY_VEL_D, Z_VEL_P, Z_VEL_I, XY_P, Z_P, HOVER = range(12)
NG = 12


@njit(cache=True)
def yaw_command(yaw_cmd, yaw_sp, yawrate_sp, yaw_now, flying, dt):
    """The yaw the attitude loop tracks: the absolute setpoint, or the last command advanced by a
    yaw-rate setpoint (NaN yaw rate: absolute); the current yaw while not flying. In place."""
    for i in range(yaw_cmd.shape[0]):
        if not flying[i]:
            yaw_cmd[i] = yaw_now[i]
        elif math.isnan(yawrate_sp[i]):
            yaw_cmd[i] = yaw_sp[i]
        else:
            yaw_cmd[i] = (yaw_cmd[i] + yawrate_sp[i] * dt + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def control_step(pos, vel, pos_sp, vel_ff, z_up, flying, yaw_sp, gains, vel_int, vel_prev, vel_dot, dt,
                 out_vel_sp, out_roll, out_pitch, out_thrust):
    n = pos.shape[0]
    vs = np.empty(3)
    acc = np.empty(3)
    err = np.empty(3)
    for i in range(n):
        g = gains[i]
        if not flying[i]:      # controllers reset while not flying
            for a in range(3):
                vel_int[i, a] = 0.0
                vel_dot[i, a] = 0.0
        for a in range(3):     # velocity derivative filter
            vel_dot[i, a] = 0.7 * vel_dot[i, a] + 0.3 * (vel[i, a] - vel_prev[i, a]) / dt
            vel_prev[i, a] = vel[i, a]
        # position P + feed-forward, limits
        for a in range(3):
            kp = g[XY_P] if a < 2 else g[Z_P]
            ff = vel_ff[i, a]
            v = 0.0 if math.isnan(ff) else ff
            ps = pos_sp[i, a]
            if not math.isnan(ps):
                v += kp * (ps - pos[i, a])
            vs[a] = v
        xy = math.hypot(vs[0], vs[1])
        if xy > g[XY_VEL_MAX]:
            s = g[XY_VEL_MAX] / max(xy, 1e-9)
            vs[0] *= s
            vs[1] *= s
        up = min(g[Z_VEL_MAX_UP], z_up[i])
        vs[2] = min(max(vs[2], -up), g[Z_VEL_MAX_DN])
        for a in range(3):
            out_vel_sp[i, a] = vs[a]
        # velocity PID -> acceleration
        for a in range(3):
            err[a] = vs[a] - vel[i, a]
        acc[0] = g[XY_VEL_P] * err[0] + vel_int[i, 0] - g[XY_VEL_D] * vel_dot[i, 0]
        acc[1] = g[XY_VEL_P] * err[1] + vel_int[i, 1] - g[XY_VEL_D] * vel_dot[i, 1]
        acc[2] = g[Z_VEL_P] * err[2] + vel_int[i, 2]
        hover = g[HOVER]
        bx, by, bz = -acc[0], -acc[1], G
        norm = math.sqrt(bx * bx + by * by + bz * bz)
        bx /= norm
        by /= norm
        bz /= norm
        cos_max = math.cos(g[TILT_MAX])
        if bz < cos_max:
            hxy = math.hypot(bx, by)
            sn = math.sin(g[TILT_MAX])
            bx = bx / hxy * sn
            by = by / hxy * sn
            bz = cos_max
        thr_z = acc[2] * (hover / G) - hover
        coll = min(thr_z / bz, -THRUST_MIN)
        tx, ty, tz = bx * coll, by * coll, bz * coll
        tz = min(max(tz, -THRUST_MAX), -THRUST_MIN)
        room = math.sqrt(max(THRUST_MAX * THRUST_MAX - tz * tz, 0.0))
        txy = math.hypot(tx, ty)
        scale = 1.0
        if txy > room:
            scale = room / max(txy, 1e-9)
            tx *= scale
            ty *= scale
        # integrator with anti-windup
        if flying[i]:
            sat_z = (thr_z <= -THRUST_MAX and err[2] < 0) or (thr_z >= -THRUST_MIN and err[2] > 0)
            if scale >= 1.0:
                vel_int[i, 0] += g[XY_VEL_I] * err[0] * dt
                vel_int[i, 1] += g[XY_VEL_I] * err[1] * dt
            if not sat_z:
                vel_int[i, 2] += g[Z_VEL_I] * err[2] * dt
            for a in range(2):
                vel_int[i, a] = min(max(vel_int[i, a], -5.0), 5.0)
            vel_int[i, 2] = min(max(vel_int[i, 2], -G * 0.6), G * 0.6)
        # thrust vector -> attitude (body z along -thrust), ZYX Euler
        mag = math.sqrt(tx * tx + ty * ty + tz * tz)
        zx, zy, zz = -tx / mag, -ty / mag, -tz / mag
        yaw = yaw_sp[i]
        cx, cy = -math.sin(yaw), math.cos(yaw)
        # body_x = y_c x body_z
        xx = cy * zz
        xy_ = -cx * zz
        xz = cx * zy - cy * zx
        xn = max(math.sqrt(xx * xx + xy_ * xy_ + xz * xz), 1e-9)
        xx /= xn
        xy_ /= xn
        xz /= xn
        # body_y = body_z x body_x (only its z component is needed)
        yz = zx * xy_ - zy * xx
        out_roll[i] = math.atan2(yz, zz)
        out_pitch[i] = -math.asin(min(max(xz, -1.0), 1.0))
        out_thrust[i] = mag


@njit(cache=True)
def _body_z(roll, pitch, yaw):
    """The body z axis in NED for ZYX Euler angles (third column of body-to-world)."""
    return (math.cos(yaw) * math.sin(pitch) * math.cos(roll) + math.sin(yaw) * math.sin(roll),
            math.sin(yaw) * math.sin(pitch) * math.cos(roll) - math.cos(yaw) * math.sin(roll),
            math.cos(pitch) * math.cos(roll))


@njit(cache=True)
def point_step(pos, vel, att, rates, thrust, roll_sp, pitch_sp, yaw_sp, thrust_sp, motor, hover, steps, h,
               att_tau, thr_tau, yaw_p, yaw_rate_max, drag):
    n = pos.shape[0]
    a_att = h / (att_tau + h)
    a_thr = h / (thr_tau + h)
    for i in range(n):
        fly = motor[i] == 2
        target = thrust_sp[i] if fly else (0.05 if motor[i] == 1 else 0.0)
        for _ in range(steps):
            r0, p0, y0 = att[i, 0], att[i, 1], att[i, 2]
            if fly:
                # Tilt priority, as PX4's attitude controller has it: the thrust direction (body z
                # in the world) follows the setpoint's direction with the attitude lag, whatever
                # the yaw does; roll and pitch are then read back about the current yaw. Lagging
                # roll and pitch as Euler angles about a yaw that is still turning would point the
                # thrust where the controller never asked (a fast-turning yaw setpoint made the
                # velocity run away).
                sx, sy, sz = _body_z(roll_sp[i], pitch_sp[i], yaw_sp[i])
                cx, cy, cz = _body_z(r0, p0, y0)
                cx += a_att * (sx - cx)
                cy += a_att * (sy - cy)
                cz += a_att * (sz - cz)
                norm = math.sqrt(cx * cx + cy * cy + cz * cz)
                cx, cy, cz = cx / norm, cy / norm, cz / norm
                e = (yaw_sp[i] - y0 + math.pi) % (2.0 * math.pi) - math.pi
                rate = min(max(e * yaw_p, -yaw_rate_max), yaw_rate_max)
                yaw_new = (y0 + rate * h + math.pi) % (2.0 * math.pi) - math.pi
                fwd = math.cos(yaw_new) * cx + math.sin(yaw_new) * cy  # = sin(pitch) cos(roll)
                right = -math.sin(yaw_new) * cx + math.cos(yaw_new) * cy  # = -sin(roll)
                att[i, 0] = math.asin(min(1.0, max(-1.0, -right)))
                att[i, 1] = math.atan2(fwd, cz)
                att[i, 2] = yaw_new
            else:
                att[i, 0] = 0.0 * att[i, 0]
                att[i, 1] = 0.0 * att[i, 1]
            rates[i, 0] = (att[i, 0] - r0) / h
            rates[i, 1] = (att[i, 1] - p0) / h
            rates[i, 2] = ((att[i, 2] - y0 + math.pi) % (2.0 * math.pi) - math.pi) / h
            thrust[i] += a_thr * (target - thrust[i])
            roll, pitch, yaw = att[i, 0], att[i, 1], att[i, 2]
            bzx, bzy, bzz = _body_z(roll, pitch, yaw)
            k = thrust[i] * (G / hover)
            ax = -bzx * k - drag * vel[i, 0]
            ay = -bzy * k - drag * vel[i, 1]
            az = -bzz * k + G - drag * vel[i, 2]
            vel[i, 0] += ax * h
            vel[i, 1] += ay * h
            vel[i, 2] += az * h
            pos[i, 0] += vel[i, 0] * h
            pos[i, 1] += vel[i, 1] * h
            pos[i, 2] += vel[i, 2] * h
            if pos[i, 2] >= 0.0:
                pos[i, 2] = 0.0
                if vel[i, 2] > 0.0:
                    vel[i, 0] = 0.0
                    vel[i, 1] = 0.0
                    vel[i, 2] = 0.0
                if thrust[i] < hover * 0.98:
                    vel[i, 0] = 0.0
                    vel[i, 1] = 0.0
                    vel[i, 2] = 0.0
                    att[i, 0] = 0.0
                    att[i, 1] = 0.0
