"""Solids as Couzin neighbours: the closest point of each solid column, the line of sight
through the columns, and the operator's push into a face shed near it.

A solid is a column ``n_min <= north <= n_max, e_min <= east <= e_max`` of every height (a
wall with a gap is two of them, ``obstacles.environment_tables``). Three rules (docs/swarm.md,
"Walls as neighbours"):

- **top-priority repulsion**: a solid whose closest point is nearer than the clearance the
  agent needs to stop closing on it, ``margin + R (1 - sin beta)`` (R = s/omega the turning
  radius, beta the angle between the heading and the line to the closest point: R head-on,
  only the margin when flying along the face), is a repulsion neighbour that outranks every
  other: d_i = the sum over those solids of the unit vector away from the closest point plus
  the unit vector along the face toward the side the heading leans to (eq. 1 with the solids
  as the neighbours, turned 45 deg along the face so that the turn away is horizontal and
  well defined). The closest point covers faces, edges and corners alike.
- **line of sight**: an agent does not perceive a neighbour behind a solid (the segment
  between them crosses a column), in any zone.
- **no push into a face**: within ``R + margin`` of a solid, the component of the operator's
  alpha*u_i that points into it is removed, so the operator can slide agents along a face
  but never press them into it.
"""

from __future__ import annotations

import math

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
    """The distance at which a solid becomes a repulsion neighbour, for an agent whose heading
    closes on it with cos(angle to the line toward it) = ``closing``: the normal distance a
    turn of radius turn_m covers before it runs parallel, turn_m (1 - sin beta), plus the
    margin (only the margin when not closing)."""
    if closing <= 0.0:
        return margin_m
    return margin_m + turn_m * (1.0 - math.sqrt(max(0.0, 1.0 - closing * closing)))


@njit(cache=True)
def wall_repulsion(pos, head, active, boxes, turn_m, margin_m, normalise, desired, repelled):
    """Overwrite ``desired`` for every active agent that has a solid within its clearance
    (``wall_clearance``) with the sum of the unit vectors away from those solids' closest
    points (unit when ``normalise``; the previous heading when they cancel exactly), and mark
    it in ``repelled``. Returns how many agents were repelled."""
    count = 0
    for i in range(pos.shape[0]):
        repelled[i] = False
        if not active[i]:
            continue
        hx, hy, hz = head[i, 0], head[i, 1], head[i, 2]
        hn = _norm3(hx, hy, hz)
        if hn > 0.0:
            hx /= hn
            hy /= hn
        sx = sy = 0.0
        hit = False
        for k in range(boxes.shape[0]):
            d, wx, wy = closest_away(pos[i, 0], pos[i, 1], boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3])
            if d < wall_clearance(-(hx * wx + hy * wy), turn_m, margin_m):
                # away from the closest point and along the face, to the side the heading leans
                # to: 45 deg off the face, so the turn is horizontal and never toward a
                # direction exactly behind (whose turning plane is arbitrary: it dives or
                # climbs), and it stops closing as fast as turning straight away would
                tx, ty = -wy, wx
                if hx * tx + hy * ty < 0.0:
                    tx, ty = wy, -wx
                sx += wx + tx
                sy += wy + ty
                hit = True
        if not hit:
            continue
        repelled[i] = True
        count += 1
        n = math.sqrt(sx * sx + sy * sy)
        if n <= 1e-12:  # opposite faces cancel (eq. 4's rule): keep the heading
            desired[i, 0], desired[i, 1], desired[i, 2] = head[i, 0], head[i, 1], head[i, 2]
            continue
        if not normalise:
            n = 1.0
        desired[i, 0] = sx / n
        desired[i, 1] = sy / n
        desired[i, 2] = 0.0
    return count


@njit(cache=True)
def shed_into_faces(pos, active, boxes, near_m, vec):
    """Remove from each active row of ``vec`` the component pointing into any solid whose
    closest point is within ``near_m``. Returns how many rows were changed."""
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
