"""Numba kernels behind ``gcs.swarm``, one module per concern:

- ``arrays``: the array conventions (``as_f64``, ``as_bool``) and small vector helpers;
- ``cells``: the spatial hash and dense grids, and the row ranges a pair scan visits;
- ``couzin``: the zone sums of the seed's eqs. (1)-(3) and the selection of eq. (4);
- ``turning``: the turn-rate limit with angular noise, and the move;
- ``metrics``: nearest neighbours, groups, local order, order sums, close pairs.

Every kernel takes contiguous float64 / int64 / bool arrays and writes into a caller-given
output, so each compiles once (``cache=True`` keeps the machine code between processes).
"""

from gcs.swarm._kernels.arrays import _TINY, _norm3, as_bool, as_f64, unit_rows
from gcs.swarm._kernels.couzin import couzin_allpairs, couzin_celllist
from gcs.swarm._kernels.metrics import (
    autonomy_sum,
    close_pair_count,
    local_order_rows,
    nearest_distances,
    neighbour_pairs,
    order_sums,
)
from gcs.swarm._kernels.turning import move, turn

__all__ = [
    "_TINY", "_norm3", "as_bool", "as_f64", "autonomy_sum", "close_pair_count", "couzin_allpairs", "couzin_celllist",
    "local_order_rows", "move", "nearest_distances", "neighbour_pairs", "order_sums", "turn", "unit_rows",
]
