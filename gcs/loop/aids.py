"""What the operator's aids show, computed on the loop's side from the tick it just ran (the
console and the 3-D view draw these and compute no physics):

* ``mean_push_ned``: the mean over the swarm's members of the push the model added to their
  desired directions, α·u_i as applied (after any bound), in units of d_i: the arrow drawn at the
  centroid;
* ``pulled_toward_solid``: the members whose push points at a wall's solid part less than
  ``near_m`` ahead (the ray along the push meets the solid): what the "pulling toward a wall"
  warning counts.

Pure functions on arrays.
"""

from __future__ import annotations

import numpy as np

from gcs.types import Wall

__all__ = ["NEAR_SOLID_M", "mean_push_ned", "pulled_toward_solid"]

NEAR_SOLID_M = 6.0  # a push toward a solid counts within this distance of it (two avoidance ranges)
PUSH_MIN = 0.05  # and only a push at least this large (units of d_i)
RAY_STEPS = 24  # points along the push's ray (every 0.25 m over 6 m: thinner than any wall we fly)


def mean_push_ned(alpha_u_ned: np.ndarray, members: np.ndarray) -> np.ndarray:
    """(3,) mean of α·u_i over the members (zeros without members)."""
    m = np.asarray(members, dtype=bool)
    return np.asarray(alpha_u_ned, dtype=float)[m].mean(axis=0) if m.any() else np.zeros(3)


def pulled_toward_solid(pos_ned: np.ndarray, alpha_u_ned: np.ndarray, members: np.ndarray,
                        walls: tuple[Wall, ...], near_m: float = NEAR_SOLID_M) -> np.ndarray:
    """(N,) bool: members whose push (at least ``PUSH_MIN``) points at a wall's solid part less
    than ``near_m`` ahead: the ray from the agent along its push meets the solid (a push toward
    the gap, through it, does not count)."""
    pos = np.asarray(pos_ned, dtype=float)
    push = np.asarray(alpha_u_ned, dtype=float)
    mag = np.linalg.norm(push, axis=1)
    ok = np.asarray(members, dtype=bool) & np.isfinite(pos).all(axis=1) & (mag >= PUSH_MIN)
    out = np.zeros(len(pos), dtype=bool)
    if not walls or not ok.any():
        return out
    p, u = pos[ok], push[ok] / mag[ok, None]
    hit = np.zeros(len(p), dtype=bool)
    for t in np.linspace(near_m / RAY_STEPS, near_m, RAY_STEPS):
        ahead = p + t * u
        for wall in walls:
            hit |= wall.contains(ahead)
    out[ok] = hit
    return out
