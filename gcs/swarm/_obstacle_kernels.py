"""Numba kernels for the limit planes' avoidance and safety counting (see ``obstacles.py``).

Obstacles arrive as two flat tables:
- ``planes`` (K, 6): a point q (3) and the unit normal n (3) pointing into the allowed side;
  allowed is (p - q) . n > 0 (ground clearance line, ceiling, the six geofence faces); these
  are avoided here, by rays;
- ``boxes`` (W, 4): solid columns n_min <= north <= n_max, e_min <= east <= e_max, every
  height (e_min / e_max may be -inf / +inf); a wall with a gap is two such columns. Solids are
  the model's neighbours (``_kernels/walls.py``); here they are only counted (``inside_count``).
"""

from __future__ import annotations

import math

from numba import njit

from gcs.swarm._kernels import _TINY, _norm3

_INF = math.inf


@njit(cache=True)
def _ray_plane(s, vn):
    """Path length to a plane at signed distance s > 0 moving with normal component vn."""
    if vn < 0.0:
        return s / (-vn)
    return _INF


@njit(cache=True)
def _reach(c, range_m, turn_m):
    """How far along its heading an agent must react to a surface it approaches with
    cos(angle from the normal) = c: the sensing range, or farther if turning away needs it
    (turn_m * (1 - sin beta) of clearance from the surface, i.e. that divided by c along
    the ray)."""
    if c <= 0.0 or turn_m <= 0.0:
        return range_m
    need = turn_m * (1.0 - math.sqrt(max(0.0, 1.0 - c * c))) / c
    return need if need > range_m else range_m


@njit(cache=True)
def avoid(pos, head, desired, active, planes, range_m, turn_m, gain, out):
    """Unit directions: desired, overridden near the limit planes (see obstacles.avoid_obstacles)."""
    for i in range(pos.shape[0]):
        hx, hy, hz = head[i, 0], head[i, 1], head[i, 2]
        hn = _norm3(hx, hy, hz)
        hx /= hn
        hy /= hn
        hz /= hn
        if not active[i]:
            out[i, 0] = hx
            out[i, 1] = hy
            out[i, 2] = hz
            continue
        dx, dy, dz = desired[i, 0], desired[i, 1], desired[i, 2]
        dn = _norm3(dx, dy, dz)
        if dn > _TINY and math.isfinite(dn):
            dx /= dn
            dy /= dn
            dz /= dn
        else:
            dx, dy, dz = hx, hy, hz
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        push_x = push_y = push_z = 0.0
        sum_x = sum_y = sum_z = 0.0
        threats = 0
        for k in range(planes.shape[0]):
            nx, ny, nz = planes[k, 3], planes[k, 4], planes[k, 5]
            s = (px - planes[k, 0]) * nx + (py - planes[k, 1]) * ny + (pz - planes[k, 2]) * nz
            if s <= 0.0:  # already beyond the limit: full priority back inside
                t_h = 0.0
                t_d = 0.0
            else:
                t_h = _ray_plane(s, hx * nx + hy * ny + hz * nz)
                t_d = _ray_plane(s, dx * nx + dy * ny + dz * nz)
            reach = _reach(-(hx * nx + hy * ny + hz * nz), range_m, turn_m)
            if t_h < reach or t_d < range_m:
                threats += 1
                dot = dx * nx + dy * ny + dz * nz
                if dot < 0.0:  # no component into the obstacle
                    dx -= dot * nx
                    dy -= dot * ny
                    dz -= dot * nz
                if t_h < reach:
                    w = 1.0 - t_h / reach
                    push_x += w * nx
                    push_y += w * ny
                    push_z += w * nz
                sum_x += nx
                sum_y += ny
                sum_z += nz
        if threats > 0:
            dx += gain * push_x
            dy += gain * push_y
            dz += gain * push_z
            n = _norm3(dx, dy, dz)
            if n <= 1e-9:  # head-on with nothing left of the input: straight back out
                dx, dy, dz = sum_x, sum_y, sum_z
                n = _norm3(dx, dy, dz)
                if n <= 1e-9:  # opposite obstacles cancel: keep the heading
                    dx, dy, dz, n = hx, hy, hz, 1.0
            dx /= n
            dy /= n
            dz /= n
        if threats == 0 and abs(dn - 1.0) < 1e-12:  # unit already: pass it through bit for bit
            dx, dy, dz = desired[i, 0], desired[i, 1], desired[i, 2]
        out[i, 0] = dx
        out[i, 1] = dy
        out[i, 2] = dz


@njit(cache=True)
def inside_count(pos, active, planes_hard, boxes):
    """How many active agents violate a hard plane (s < 0) or sit inside a solid column."""
    count = 0
    for i in range(pos.shape[0]):
        if not active[i]:
            continue
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        bad = False
        for k in range(planes_hard.shape[0]):
            s = ((px - planes_hard[k, 0]) * planes_hard[k, 3] + (py - planes_hard[k, 1]) * planes_hard[k, 4]
                 + (pz - planes_hard[k, 2]) * planes_hard[k, 5])
            if s < 0.0:
                bad = True
        for k in range(boxes.shape[0]):
            if boxes[k, 0] <= px <= boxes[k, 1] and boxes[k, 2] <= py <= boxes[k, 3]:
                bad = True
        if bad:
            count += 1
    return count
