"""Obstacle avoidance with priority over the social rules, and safety-event counting.

Each obstacle is a surface the agent must not cross: the ground clearance line, the ceiling,
the six faces of the geofence box, and each wall's two solid columns either side of its gap.
An obstacle *threatens* an agent when the ray along its heading, or along the direction it
is being asked to take, reaches the obstacle within ``env.avoid_range_m``, or when the
heading closes on it with less clearance than turning away needs (``turn_m``, see
``turn_range_m``), or when the agent is already beyond it. For every threat the component of the direction into that obstacle is
removed and, when the heading itself is on a collision course, a push along the obstacle's
outward normal is added, growing from 0 where the threat starts to ``AVOID_GAIN`` at
contact. Because threats are found by rays, not by distance, an agent flying along a wall
or straight through a gap is not pushed by the gap's edges; only a course that would strike
solid wall within range is corrected. See docs/swarm.md.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from gcs.swarm import _kernels, _obstacle_kernels
from gcs.swarm._kernels import walls as _walls
from gcs.swarm.metrics import close_pair_count
from gcs.types import Environment

__all__ = ["AVOID_GAIN", "TURN_MARGIN", "avoid_obstacles", "environment_tables", "safety_events", "solid_contacts",
           "turn_radius_m", "turn_range_m"]

AVOID_GAIN = 2.0
# An agent at speed s turning at omega needs a clearance of s/omega * (1 - sin beta) from a
# plane it approaches at beta from the normal to stop closing on it (s/omega head-on: 4.3 m
# at 3 m/s and 40 deg/s). The limit planes are reacted to TURN_MARGIN times that early: the
# ray rule blends toward the input's tangential part and noise disturbs the turn (docs/swarm.md).
TURN_MARGIN = 3.0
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


def turn_range_m(speed_m_s: float, turn_rate_deg_s: float) -> float:
    """TURN_MARGIN times the turning radius: how early a limit plane ahead is reacted to."""
    return TURN_MARGIN * turn_radius_m(speed_m_s, turn_rate_deg_s)


def avoid_obstacles(
    pos_ned: np.ndarray,
    heading_ned: np.ndarray,
    desired_ned: np.ndarray,
    env: Environment,
    active: np.ndarray | None = None,
    turn_m: float = 0.0,
) -> np.ndarray:
    """(N,3) unit directions: ``desired_ned`` (normalised), overridden near the limit planes
    (ground clearance line, ceiling, geofence faces; solids are ``step``'s neighbours).

    ``desired_ned`` may be any length (it is d + alpha*u); a zero row means "keep heading".
    Inactive rows return the heading. A plane ahead threatens within ``env.avoid_range_m``
    along the ray, or earlier when the agent, turning with radius ``turn_m`` (0: ignore),
    would otherwise run out of room: the clearance it needs approaching at beta from the
    normal is turn_m * (1 - sin beta). ``step`` passes ``turn_range_m(speed, turn rate)``.
    """
    pos = _kernels.as_f64(pos_ned)
    head = _kernels.as_f64(heading_ned)
    desired = _kernels.as_f64(desired_ned)
    n = pos.shape[0]
    act = _kernels.as_bool(active, n)
    planes = environment_tables(env)[0]
    out = np.empty((n, 3))
    _obstacle_kernels.avoid(pos, head, desired, act, planes, float(env.avoid_range_m), float(turn_m), AVOID_GAIN, out)
    return out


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
