"""Obstacles as Couzin neighbours: the closest point of each solid column and of each limit
plane, the line of sight through the columns, and the operator's push into a face shed near it.

A solid is a column ``n_min <= north <= n_max, e_min <= east <= e_max`` of every height (a
wall with a gap is two of them); a limit plane is the ground's clearance line, the ceiling or
a geofence face (``obstacles.environment_tables``). Three rules (docs/swarm.md, "Obstacles as
neighbours"):

- **top-priority repulsion**: an obstacle whose closest point is nearer than the clearance the
  agent needs to stop closing on it, ``margin + R cos(beta)`` (R = s/omega the turning
  radius, beta the angle between the heading and the line to the closest point: R head-on,
  only the margin when flying along the face; R cos(beta) bounds what a full-rate turn closes
  whichever way it goes), is a repulsion neighbour that outranks every other: d_i = (the sum
  of the unit vectors away from those closest points, normalised) plus (the heading with its
  components into them removed, normalised): eq. 1 with the obstacles as the neighbours,
  turned 45 deg along the faces so that the turn away is well defined. The closest point covers faces, edges and
  corners alike, and a concave corner (a wall on the ground) adds both normals. The
  operator's influence does not reach an agent an obstacle repels (``gcs.swarm.step``).
- **line of sight**: an agent does not perceive a neighbour behind a solid (the segment
  between them crosses a column), in any zone.
- **no push into a face**: within ``R + margin`` of an obstacle, the component of the
  operator's alpha*u_i that points into it is removed, so the operator can slide agents along
  a face but never press them into it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gcs.swarm._kernels.arrays import _norm3

_INF = math.inf


@njit(cache=True)
def closest_away(px, py, nmin, nmax, emin, emax):
    """(distance, unit away vector north, east) from the column's closest point to (px, py);
    inside the column: (0, the outward normal of the nearest face)."""
    cx = min(max(px, nmin), nmax)
    cy = min(max(py, emin), emax)
    dx = px - cx
    dy = py - cy
    d = math.sqrt(dx * dx + dy * dy)
    if d > 0.0:
        return d, dx / d, dy / d
    best = px - nmin
    wx, wy = -1.0, 0.0
    if nmax - px < best:
        best = nmax - px
        wx, wy = 1.0, 0.0
    if py - emin < best:
        best = py - emin
        wx, wy = 0.0, -1.0
    if emax - py < best:
        wx, wy = 0.0, 1.0
    return 0.0, wx, wy


@njit(cache=True)
def segment_blocked(ax, ay, bx, by, boxes):
    """Whether the horizontal segment from (ax, ay) to (bx, by) passes through a solid column
    (Liang-Barsky clipping against each rectangle; touching a face counts as blocked)."""
    dx = bx - ax
    dy = by - ay
    for k in range(boxes.shape[0]):
        t0 = 0.0
        t1 = 1.0
        ok = True
        for side in range(4):
            if side == 0:
                p, q = -dx, ax - boxes[k, 0]
            elif side == 1:
                p, q = dx, boxes[k, 1] - ax
            elif side == 2:
                p, q = -dy, ay - boxes[k, 2]
            else:
                p, q = dy, boxes[k, 3] - ay
            if p == 0.0:
                if q < 0.0:  # parallel to this side and outside it
                    ok = False
                    break
            else:
                r = q / p
                if p < 0.0:
                    if r > t1:
                        ok = False
                        break
                    if r > t0:
                        t0 = r
                else:
                    if r < t0:
                        ok = False
                        break
                    if r < t1:
                        t1 = r
        if ok and t0 <= t1:
            return True
    return False


@njit(cache=True)
def wall_clearance(closing, turn_m, margin_m):
    """The distance at which an obstacle becomes a repulsion neighbour, for an agent whose
    heading closes on it with cos(angle to the line toward it) = ``closing``: the margin plus
    turn_m * closing, the most a turn of radius turn_m at full rate closes on it before it
    runs parallel, whichever way the turn goes (as long as it does not turn toward it; the
    best way, straight away from it, closes turn_m (1 - sin beta)). Only the margin when not
    closing."""
    if closing <= 0.0:
        return margin_m
    return margin_m + turn_m * closing


@njit(cache=True)
def _plane_away(px, py, pz, planes, k):
    """(distance, unit away vector) from limit plane k (q, n; allowed where (p - q).n > 0): the
    signed distance clamped at 0 beyond the plane, and the plane's normal."""
    nx, ny, nz = planes[k, 3], planes[k, 4], planes[k, 5]
    s = (px - planes[k, 0]) * nx + (py - planes[k, 1]) * ny + (pz - planes[k, 2]) * nz
    return max(s, 0.0), nx, ny, nz


@njit(cache=True)
def obstacle_repulsion(pos, head, active, boxes, planes, turn_m, margin_m, normalise, desired, repelled):
    """Overwrite ``desired`` for every active agent that has an obstacle within its clearance
    (``wall_clearance``: a solid column's closest point, or a limit plane) and mark it in
    ``repelled``: d = A/|A| + T/|T| (unit when ``normalise``), A the sum of the unit vectors
    away from those obstacles, T the heading with its components into them removed (along the
    faces, on the side the heading leans to; a horizontal perpendicular of A when nothing is
    left): the turn goes in the plane of the heading and the way out, and never toward a
    direction exactly behind, whose turning plane is arbitrary. Returns how many agents were
    repelled."""
    count = 0
    nw = boxes.shape[0] + planes.shape[0]
    normals = np.empty((nw, 3))
    for i in range(pos.shape[0]):
        repelled[i] = False
        if not active[i]:
            continue
        hx, hy, hz = head[i, 0], head[i, 1], head[i, 2]
        hn = _norm3(hx, hy, hz)
        if hn > 0.0:
            hx /= hn
            hy /= hn
            hz /= hn
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        # which obstacles repel (within the heading's clearance): the solids first; a limit
        # plane's normal joins the way out only when no solid repels (a wall's turn is
        # horizontal, and a vertical share of the turn would slow it: R cos(beta) bounds a
        # horizontal turn only)
        ax = ay = az = 0.0
        solid = False
        for k in range(boxes.shape[0]):
            d, wx, wy = closest_away(px, py, boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3])
            if d < wall_clearance(-(hx * wx + hy * wy), turn_m, margin_m):
                solid = True
                ax += wx
                ay += wy
        plane = False
        for k in range(planes.shape[0]):
            d, wx, wy, wz = _plane_away(px, py, pz, planes, k)
            if d < wall_clearance(-(hx * wx + hy * wy + hz * wz), turn_m, margin_m):
                plane = True
                if not solid:
                    ax += wx
                    ay += wy
                    az += wz
        if not solid and not plane:
            continue
        # the along-the-face part: the heading without its components into every obstacle
        # within the head-on clearance that it closes on (closing or not as the heading turns,
        # a concave corner's faces all stay in: the way out cannot flip between steps)
        reach = margin_m + turn_m
        m = 0
        for k in range(boxes.shape[0]):
            d, wx, wy = closest_away(px, py, boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3])
            if d < reach:
                normals[m, 0], normals[m, 1], normals[m, 2] = wx, wy, 0.0
                m += 1
        for k in range(planes.shape[0]):
            d, wx, wy, wz = _plane_away(px, py, pz, planes, k)
            if d < reach:
                normals[m, 0], normals[m, 1], normals[m, 2] = wx, wy, wz
                m += 1
        if m == 0:
            continue
        repelled[i] = True
        count += 1
        an = _norm3(ax, ay, az)
        if an <= 1e-12:  # opposite obstacles cancel (eq. 4's rule): keep the heading
            desired[i, 0], desired[i, 1], desired[i, 2] = head[i, 0], head[i, 1], head[i, 2]
            continue
        ax /= an
        ay /= an
        az /= an
        tx, ty, tz = hx, hy, hz
        for r in range(m):
            dot = tx * normals[r, 0] + ty * normals[r, 1] + tz * normals[r, 2]
            if dot < 0.0:
                tx -= dot * normals[r, 0]
                ty -= dot * normals[r, 1]
                tz -= dot * normals[r, 2]
        tn = _norm3(tx, ty, tz)
        if tn <= 1e-9:  # straight at it: along the face, either way
            tx, ty, tz = -ay, ax, 0.0
            tn = _norm3(tx, ty, tz)
        if tn > 1e-9:
            ax += tx / tn
            ay += ty / tn
            az += tz / tn
        n = _norm3(ax, ay, az) if normalise else 1.0
        desired[i, 0] = ax / n
        desired[i, 1] = ay / n
        desired[i, 2] = az / n
    return count


@njit(cache=True)
def shed_into_faces(pos, active, boxes, planes, near_m, vec):
    """Remove from each active row of ``vec`` the component pointing into any obstacle (solid
    column or limit plane) closer than ``near_m``. Returns how many rows were changed."""
    changed = 0
    for i in range(pos.shape[0]):
        if not active[i]:
            continue
        hit = False
        for k in range(boxes.shape[0]):
            d, wx, wy = closest_away(pos[i, 0], pos[i, 1], boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3])
            if d >= near_m:
                continue
            dot = vec[i, 0] * wx + vec[i, 1] * wy
            if dot < 0.0:
                vec[i, 0] -= dot * wx
                vec[i, 1] -= dot * wy
                hit = True
        for k in range(planes.shape[0]):
            d, wx, wy, wz = _plane_away(pos[i, 0], pos[i, 1], pos[i, 2], planes, k)
            if d >= near_m:
                continue
            dot = vec[i, 0] * wx + vec[i, 1] * wy + vec[i, 2] * wz
            if dot < 0.0:
                vec[i, 0] -= dot * wx
                vec[i, 1] -= dot * wy
                vec[i, 2] -= dot * wz
                hit = True
        if hit:
            changed += 1
    return changed


@njit(cache=True)
def inside_solids(pos, active, boxes):
    """How many active agents are inside a solid column (faces included)."""
    count = 0
    for i in range(pos.shape[0]):
        if not active[i]:
            continue
        for k in range(boxes.shape[0]):
            if boxes[k, 0] <= pos[i, 0] <= boxes[k, 1] and boxes[k, 2] <= pos[i, 1] <= boxes[k, 3]:
                count += 1
                break
    return count


@njit(cache=True)
def near_solids(pos, idx, boxes, reach_m):
    """The positions k in idx of the agents within reach_m of a solid (candidates for a pair
    the line of sight blocks: a pair closer than reach_m across a solid has both ends so)."""
    out = []
    for k in range(idx.shape[0]):
        i = idx[k]
        for b in range(boxes.shape[0]):
            d, _, _ = closest_away(pos[i, 0], pos[i, 1], boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3])
            if d < reach_m:
                out.append(k)
                break
    return out
