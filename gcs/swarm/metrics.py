"""Order parameters and group metrics of Couzin et al. (2002), over active agents only."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.swarm import _kernels

__all__ = [
    "NeighbourStats", "OrderParameters", "order_parameters", "autonomy_share", "centroid", "close_pair_count", "count_groups", "local_order", "milling",
    "nearest_neighbour_distances", "neighbour_stats", "polarisation",
]


def _active(n: int, active: np.ndarray | None) -> np.ndarray:
    if active is None:
        return np.ones(n, dtype=bool)
    return np.broadcast_to(np.asarray(active, dtype=bool), (n,))


@dataclass(frozen=True, eq=False)
class OrderParameters:
    """p_group, m_group, the centroid and the circular mean yaw of the headings, in one pass."""

    p_group: float  # |sum_i v_i| / N
    m_group: float  # |sum_i r_ic x v_i| / N
    centroid_ned: np.ndarray  # (3,) mean position (zeros when no agent is active)
    yaw_mean_rad: float  # circular mean of atan2(v_e, v_n); NaN when no agent is active
    n_active: int


def order_parameters(pos_ned: np.ndarray, heading_ned: np.ndarray, active: np.ndarray | None) -> OrderParameters:
    """The order parameters of Couzin et al. (2002) over the active agents (v_i unit headings,
    r_ic the unit vector from the centroid to agent i), one O(N) numba pass."""
    p = _kernels.as_f64(pos_ned)
    out = np.empty(8)
    _kernels.order_sums(p, _kernels.as_f64(heading_ned), _kernels.as_bool(active, len(p)), out)
    n = int(out[0])
    yaw = float(np.arctan2(out[7] / n, out[6] / n)) if n else float("nan")
    return OrderParameters(float(out[1]), float(out[2]), out[3:6].copy(), yaw, n)


def polarisation(heading_ned: np.ndarray, active: np.ndarray | None) -> float:
    """p_group = |sum_i v_i| / N over the active agents (v_i unit headings); 0 when none."""
    h = _kernels.as_f64(heading_ned)
    return order_parameters(np.zeros_like(h), h, active).p_group


def centroid(pos_ned: np.ndarray, active: np.ndarray | None) -> np.ndarray:
    """Mean position (3,) of the active agents (NaN-free: zeros when there are none)."""
    p = _kernels.as_f64(pos_ned)
    return order_parameters(p, np.zeros_like(p), active).centroid_ned


def milling(pos_ned: np.ndarray, heading_ned: np.ndarray, active: np.ndarray | None) -> float:
    """m_group = |sum_i r_ic x v_i| / N, r_ic the unit vector from the centroid to agent i."""
    return order_parameters(pos_ned, heading_ned, active).m_group


def nearest_neighbour_distances(pos_ned: np.ndarray, active: np.ndarray | None) -> np.ndarray:
    """(n_active,) distance of each active agent to its nearest active neighbour (inf if alone)."""
    p = _kernels.as_f64(pos_ned)
    idx = np.flatnonzero(_active(len(p), active))
    hint = 0.0
    if len(idx) > 2000:  # cell size from the inter-quartile box, which holds ~1/8 of the agents
        q25, q75 = np.percentile(p[idx], [25.0, 75.0], axis=0)
        box = np.maximum(q75 - q25, 1e-6 * max(float(np.ptp(p[idx])), 1e-9))
        hint = float(np.cbrt(np.prod(box) / (len(idx) / 8.0)))
    return _kernels.nearest_distances(p, idx, hint)


@dataclass(frozen=True, eq=False)
class NeighbourStats:
    """The neighbour metrics of one configuration, from one pass over the close pairs."""

    nn_m: np.ndarray  # (n_active,) distance to the nearest agent within the link radius; inf if none
    local_order: np.ndarray  # (n_active,) |v_i + sum_j v_j| / (1 + n_i) within the local radius; NaN if n_i = 0
    n_groups: int  # connected components, agents linked when closer than the link radius
    largest_group: int = 0  # agents in the largest of them


def _pairs(pos_ned: np.ndarray, heading_ned: np.ndarray | None, active: np.ndarray | None, *, scan_m: float,
           link_m: float = 0.0, local_m: float = 0.0, nn: bool = False, local: bool = False,
           groups: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, np.ndarray, int]:
    p = _kernels.as_f64(pos_ned)
    idx = np.flatnonzero(_active(len(p), active))
    m = len(idx)
    nn2 = np.full(m if nn else 0, np.inf)
    acc = np.zeros((m if local else 0, 3))
    cnt = np.zeros(m if local else 0, dtype=np.int64)
    if local:
        h = _kernels.as_f64(heading_ned)
        unit_h = np.empty_like(h)
        _kernels.unit_rows(h, np.tile([1.0, 0.0, 0.0], (len(h), 1)), unit_h)
    else:
        unit_h = np.zeros((0, 3))
    _, n_groups, largest = _kernels.neighbour_pairs(p, unit_h, idx, float(scan_m), float(link_m), float(local_m),
                                                    0.0, nn, local, groups, nn2, acc, cnt)
    return nn2, acc, cnt, int(n_groups), idx, int(largest)


def _local(acc: np.ndarray, cnt: np.ndarray, heading_ned: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """|v_i + sum_j v_j| / (1 + n_i) per agent idx[k] (NaN with no neighbour), in one kernel
    pass: the numpy version of it took 0.6 ms at N = 10 000, the kernel 0.07 ms."""
    out = np.empty(len(idx))
    _kernels.local_order_rows(acc, cnt, _kernels.as_f64(heading_ned), idx, out)
    return out


def count_groups(pos_ned: np.ndarray, active: np.ndarray | None, link_radius_m: float) -> int:
    """Connected components of active agents, two agents linked when closer than link_radius_m."""
    if link_radius_m <= 0:
        return int(_active(len(pos_ned), active).sum())
    return _pairs(pos_ned, None, active, scan_m=link_radius_m, link_m=link_radius_m, groups=True)[3]


def close_pair_count(pos_ned: np.ndarray, active: np.ndarray | None, radius_m: float) -> int:
    """Pairs of active agents closer than radius_m (each pair once)."""
    if radius_m <= 0:
        return 0
    p = _kernels.as_f64(pos_ned)
    return int(_kernels.close_pair_count(p, np.flatnonzero(_active(len(p), active)), float(radius_m)))


def local_order(pos_ned: np.ndarray, heading_ned: np.ndarray, active: np.ndarray | None,
                radius_m: float) -> np.ndarray:
    """(n_active,) local polarisation: for each active agent, |v_i + sum_j v_j| / (1 + n_i)
    over its n_i active neighbours closer than ``radius_m`` (every direction, no blind cone);
    NaN for an agent with none. A cell list of ``radius_m`` cells: O(N) for a bounded density."""
    n_active = int(_active(len(pos_ned), active).sum())
    if radius_m <= 0:
        return np.full(n_active, np.nan)
    _, acc, cnt, _, idx, _ = _pairs(pos_ned, heading_ned, active, scan_m=radius_m, local_m=radius_m, local=True)
    return _local(acc, cnt, heading_ned, idx)


def neighbour_stats(pos_ned: np.ndarray, heading_ned: np.ndarray, active: np.ndarray | None,
                    link_radius_m: float, local_radius_m: float) -> NeighbourStats:
    """Nearest neighbours within ``link_radius_m``, local order within ``local_radius_m`` and
    the groups under ``link_radius_m``, in one cell-list pass (O(N) for a bounded density,
    what the scenario recorder uses every measured tick)."""
    scan = max(float(link_radius_m), float(local_radius_m))
    nn2, acc, cnt, groups, idx, largest = _pairs(pos_ned, heading_ned, active, scan_m=scan, link_m=link_radius_m,
                                                 local_m=local_radius_m, nn=True, local=True, groups=True)
    return NeighbourStats(np.sqrt(nn2), _local(acc, cnt, heading_ned, idx), groups, largest)


def autonomy_share(desired_ned: np.ndarray, alpha_u_ned: np.ndarray | None, active: np.ndarray | None) -> float:
    """Mean over the active agents of |d_i| / (|d_i| + |alpha u_i|): 1 when the agents steer by
    their own rules alone, toward 0 when the operator's term dominates d_i' = d_i + alpha u_i.

    ``desired_ned`` is d_i on the scale the model adds the influence to (``StepResult``), and
    ``alpha_u_ned`` what was added (None: nothing). An agent with d_i = alpha u_i = 0 counts
    as autonomous (1). NaN when no agent is active.
    """
    d = _kernels.as_f64(desired_ned)
    act = _kernels.as_bool(active, len(d))
    if alpha_u_ned is None:
        return 1.0 if act.any() else float("nan")
    total, n = _kernels.autonomy_sum(d, _kernels.as_f64(alpha_u_ned), act)
    return float(total / n) if n else float("nan")
