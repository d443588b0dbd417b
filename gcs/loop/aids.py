"""What the operator's aids show, computed on the loop's side from the tick it just ran (the
console and the 3-D view draw these and compute no physics):

* ``mean_push_ned``: the mean over the swarm's members of the push the model added to their
  desired directions, α·u_i as applied (after any bound), in units of d_i: the arrow drawn at the
  centroid;
* ``pulled_toward_solid``: the members whose push points at a wall's solid part less than
  ``near_m`` ahead (the ray along the push meets the solid): what the "pulling toward a wall"
  warning counts;
* ``live_figures``: this tick's figures of the science's autonomy (issue 18; the run's own are the
  recorder's, ``gcs/loop/metrics.py``), for the swarm panel, once the tick carries them.

Pure functions on arrays.
"""

from __future__ import annotations

import numpy as np

from gcs.loop import metrics as _metrics
from gcs.types import Wall

__all__ = ["LIVE_FIGURES", "NEAR_SOLID_M", "live_figures", "mean_push_ned", "pulled_toward_solid"]

# the LoopSnapshot fields live_figures fills (None while the loop has no such figure)
LIVE_FIGURES = ("turn_agreement", "intrusion_median", "bound_bind_fraction")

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


def live_figures(out: object, members: np.ndarray, influenced: bool) -> dict[str, float | None]:
    """This tick's turn agreement (median over the members of the cosine between the executed and
    the operator-free turn), intrusion (median over the members, the recorder's ``intrusion``)
    and bound bind fraction (share of the members a bound of the law binds). Each is None while
    the tick output carries no such per-agent figure (``turn_cos`` and ``bound`` come with the
    science's tick; before it the swarm panel shows the autonomy share and |α u|) or while no
    hand influences the swarm."""
    figures: dict[str, float | None] = dict.fromkeys(LIVE_FIGURES)
    m = np.asarray(members, dtype=bool)
    turn, bound = getattr(out, "turn_cos", None), getattr(out, "bound", None)
    if not influenced or not m.any() or (turn is None and bound is None):
        return figures
    if turn is not None:
        tc = np.asarray(turn, dtype=float)[m]
        tc = tc[np.isfinite(tc)]
        figures["turn_agreement"] = float(np.median(tc)) if tc.size else None
    if bound is not None:
        figures["bound_bind_fraction"] = float(np.asarray(bound, dtype=bool)[m].mean())
    intrusion = getattr(_metrics, "intrusion", None)  # the science's definition, landed with the two above
    if intrusion is not None:
        figures["intrusion_median"] = float(np.median(intrusion(out.desired_ned, out.alpha_u_ned, m)))  # type: ignore[attr-defined]
    return figures
