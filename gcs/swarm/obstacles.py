"""Obstacles with priority over the social rules and the operator, and safety-event counting.

Every obstacle is a Couzin neighbour of top priority (``gcs.swarm._kernels.walls``, applied in
``gcs.swarm.step``): the solids (each wall's two columns either side of its gap) and the limit
planes (the ground's clearance line, the ceiling, the six faces of the geofence box). An
obstacle whose closest point is nearer than the clearance the agent needs to turn away from
it (``wall_clearance``: the margin plus R (1 - sin beta), R = ``turn_radius_m``) repels it and
outranks the social rules and the operator; no neighbour is perceived through a solid; near an
obstacle the operator's component into it is removed (docs/swarm.md, "Obstacles as neighbours").
"""

from __future__ import annotations

import functools
import math

import numpy as np

from gcs.swarm import _kernels, _obstacle_kernels
from gcs.swarm._kernels import walls as _walls
from gcs.swarm.metrics import close_pair_count
from gcs.types import Environment

__all__ = ["environment_tables", "repel_obstacles", "safety_events", "solid_contacts", "turn_radius_m"]

_INF = float("inf")


def _fence_planes(env: Environment) -> list[list[float]]:
    rows: list[list[float]] = []
    if env.has_geofence:
        lo, hi = env.geofence_min_ned, env.geofence_max_ned
        for axis in range(3):
            n = [0.0, 0.0, 0.0]
            n[axis] = 1.0
            rows.append([*lo, *n])  # allowed: p[axis] > lo[axis]
            n = [0.0, 0.0, 0.0]
            n[axis] = -1.0
            rows.append([*hi, *n])  # allowed: p[axis] < hi[axis]
    return rows


@functools.lru_cache(maxsize=32)
def environment_tables(env: Environment) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(avoid planes (K,6), hard planes (K',6), solid columns (W,4)) for the kernels.

    Avoid planes use the ground *clearance* line (ground_d_m - ground_clearance_m); hard
    planes, which decide safety events, use the ground itself.
    """
    avoid: list[list[float]] = []
    hard: list[list[float]] = []
    if env.ground:
        avoid.append([0.0, 0.0, env.ground_d_m - env.ground_clearance_m, 0.0, 0.0, -1.0])
        hard.append([0.0, 0.0, env.ground_d_m, 0.0, 0.0, -1.0])
    if env.ceiling_d_m is not None:
        avoid.append([0.0, 0.0, env.ceiling_d_m, 0.0, 0.0, 1.0])
        hard.append([0.0, 0.0, env.ceiling_d_m, 0.0, 0.0, 1.0])
    fence = _fence_planes(env)
    avoid += fence
    hard += fence
    boxes: list[list[float]] = []
    for w in env.walls:
        boxes.append([w.north_min_m, w.north_max_m, -_INF, w.gap_east_min_m])
        boxes.append([w.north_min_m, w.north_max_m, w.gap_east_max_m, _INF])
    tables = tuple(np.array(t, dtype=np.float64).reshape(-1, c) for t, c in ((avoid, 6), (hard, 6), (boxes, 4)))
    return tables  # writable on purpose (one numba specialisation); treat as read-only  # type: ignore[return-value]


def turn_radius_m(speed_m_s: float, turn_rate_deg_s: float) -> float:
    """R = s / omega, the radius of the tightest turn an agent can fly (4.3 m at 3 m/s and
    40 deg/s): the clearance it needs to stop closing on a surface it flies straight at
    (R (1 - sin beta) at beta from the normal)."""
    return speed_m_s / math.radians(turn_rate_deg_s)


def repel_obstacles(pos_ned: np.ndarray, heading_ned: np.ndarray, desired_ned: np.ndarray, env: Environment,
                    turn_radius: float, normalise: bool = True, active: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(desired with the obstacles' top-priority repulsion in the rows it applies to, (N,)
    which rows): what ``step`` does to d_i before the influence is added (``turn_radius`` =
    ``turn_radius_m(s, theta)``; ``normalise`` as ``CouzinParams.normalise_desired``)."""
    pos = _kernels.as_f64(pos_ned)
    head = _kernels.as_f64(heading_ned)
    out = np.array(desired_ned, dtype=np.float64)
    n = pos.shape[0]
    planes, _, solids = environment_tables(env)
    repelled = np.zeros(n, dtype=np.bool_)
    _walls.obstacle_repulsion(pos, head, _kernels.as_bool(active, n), solids, planes, float(turn_radius),
                              float(env.wall_margin_m), bool(normalise), out, repelled)
    return out, repelled


def solid_contacts(pos_ned: np.ndarray, active: np.ndarray | None, env: Environment) -> int:
    """How many active agents are inside a solid (a wall's column, faces included) now: summed
    over a run's ticks, the ``wall_contact_agent_steps`` of metrics.json."""
    pos = _kernels.as_f64(pos_ned)
    solids = environment_tables(env)[2]
    if solids.shape[0] == 0:
        return 0
    return int(_walls.inside_solids(pos, _kernels.as_bool(active, pos.shape[0]), solids))


def safety_events(pos_ned: np.ndarray, active: np.ndarray | None, env: Environment,
                  count_pairs: bool = True) -> tuple[int, int]:
    """(agents inside a wall, below the ground, above the ceiling or outside the fence;
    pairs of agents closer than ``env.min_separation_m``), active agents only. With
    ``count_pairs`` False the pairs are not counted (0): for a caller that has them already
    (``StepResult.close_pairs_before``)."""
    pos = _kernels.as_f64(pos_ned)
    n = pos.shape[0]
    act = _kernels.as_bool(active, n)
    _, hard, boxes = environment_tables(env)
    inside = int(_obstacle_kernels.inside_count(pos, act, hard, boxes))
    pairs = 0
    if count_pairs and env.min_separation_m > 0 and n > 1:
        pairs = close_pair_count(pos, act, float(env.min_separation_m))
    return inside, int(pairs)
