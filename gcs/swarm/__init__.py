"""The Couzin swarm model on (N,3) arrays (pure maths: numpy, numba, gcs.types).

``step`` is the whole transition: social rules (``couzin_directions``), the operator's
influence added by the caller's ``u_ned``/``alpha``, obstacles as top-priority neighbours (``repel_obstacles``),
the turn-rate limit with noise (``turn_toward``) and the move. The order parameters are pure
functions of positions and headings. See docs/swarm.md.
"""

from gcs.swarm.metrics import (
    NeighbourStats,
    autonomy_share,
    centroid,
    count_groups,
    local_order,
    milling,
    nearest_neighbour_distances,
    neighbour_stats,
    order_parameters,
    polarisation,
)
from gcs.swarm.model import ALLPAIRS_MAX_N, StepResult, couzin_directions, step, turn_toward
from gcs.swarm.obstacles import repel_obstacles, safety_events, solid_contacts

__all__ = [
    "ALLPAIRS_MAX_N",
    "NeighbourStats",
    "StepResult",
    "autonomy_share",
    "centroid",
    "count_groups",
    "couzin_directions",
    "local_order",
    "milling",
    "nearest_neighbour_distances",
    "neighbour_stats",
    "order_parameters",
    "polarisation",
    "repel_obstacles",
    "safety_events",
    "solid_contacts",
    "step",
    "turn_toward",
]
