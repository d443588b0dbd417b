"""Numba kernels for safety counting (``obstacles.safety_events``).

Obstacles arrive as two flat tables:
- ``planes`` (K, 6): a point q (3) and the unit normal n (3) pointing into the allowed side;
  allowed is (p - q) . n > 0 (ground, ceiling, the six geofence faces);
- ``boxes`` (W, 4): solid columns n_min <= north <= n_max, e_min <= east <= e_max, every
  height (e_min / e_max may be -inf / +inf); a wall with a gap is two such columns.

Both are the model's neighbours (``_kernels/walls.py``); here they are only counted.
"""

from __future__ import annotations

from numba import njit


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
