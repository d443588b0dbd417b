"""Order parameters and group metrics of Couzin et al. (2002), over active agents only."""

from __future__ import annotations

import numpy as np

from gcs.swarm import _kernels

__all__ = [
    "autonomy_share", "centroid", "count_groups", "local_order", "milling", "nearest_neighbour_distances",
    "polarisation",
]


def _active(n: int, active: np.ndarray | None) -> np.ndarray:
    if active is None:
        return np.ones(n, dtype=bool)
    return np.broadcast_to(np.asarray(active, dtype=bool), (n,))


def _unit(v: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(v, axis=1, keepdims=True)
    return np.divide(v, norms, out=np.zeros_like(v), where=norms > 0)


def polarisation(heading_ned: np.ndarray, active: np.ndarray | None) -> float:
    """p_group = |sum_i v_i| / N over the active agents (v_i unit headings); 0 when none."""
    h = np.asarray(heading_ned, dtype=float)
    v = _unit(h[_active(len(h), active)])
    return float(np.linalg.norm(v.sum(axis=0)) / len(v)) if len(v) else 0.0


def centroid(pos_ned: np.ndarray, active: np.ndarray | None) -> np.ndarray:
    """Mean position (3,) of the active agents (NaN-free: zeros when there are none)."""
    p = np.asarray(pos_ned, dtype=float)
    p = p[_active(len(p), active)]
    return p.mean(axis=0) if len(p) else np.zeros(3)


def milling(pos_ned: np.ndarray, heading_ned: np.ndarray, active: np.ndarray | None) -> float:
    """m_group = |sum_i r_ic x v_i| / N, r_ic the unit vector from the centroid to agent i."""
    p = np.asarray(pos_ned, dtype=float)
    mask = _active(len(p), active)
    p = p[mask]
    if not len(p):
        return 0.0
    r = _unit(p - p.mean(axis=0))
    v = _unit(np.asarray(heading_ned, dtype=float)[mask])
    return float(np.linalg.norm(np.cross(r, v).sum(axis=0)) / len(p))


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


def count_groups(pos_ned: np.ndarray, active: np.ndarray | None, link_radius_m: float) -> int:
    """Connected components of active agents, two agents linked when closer than link_radius_m."""
    p = _kernels.as_f64(pos_ned)
    idx = np.flatnonzero(_active(len(p), active))
    if link_radius_m <= 0:
        return int(len(idx))
    _, groups = _kernels.close_pairs(p, idx, float(link_radius_m), True)
    return int(groups)


def autonomy_share(desired_ned: np.ndarray, alpha_u_ned: np.ndarray | None, active: np.ndarray | None) -> float:
    """Mean over the active agents of |d_i| / (|d_i| + |alpha u_i|): 1 when the agents steer by
    their own rules alone, toward 0 when the operator's term dominates d_i' = d_i + alpha u_i.

    ``desired_ned`` is d_i on the scale the model adds the influence to (``StepResult``), and
    ``alpha_u_ned`` what was added (None: nothing). An agent with d_i = alpha u_i = 0 counts
    as autonomous (1). NaN when no agent is active.
    """
    d = np.asarray(desired_ned, dtype=float)
    mask = _active(len(d), active)
    if not mask.any():
        return float("nan")
    if alpha_u_ned is None:
        return 1.0
    dn = np.linalg.norm(d[mask], axis=1)
    un = np.linalg.norm(np.asarray(alpha_u_ned, dtype=float)[mask], axis=1)
    total = dn + un
    share = np.divide(dn, total, out=np.ones_like(dn), where=total > 0)
    return float(share.mean())


def local_order(pos_ned: np.ndarray, heading_ned: np.ndarray, active: np.ndarray | None,
                radius_m: float) -> np.ndarray:
    """(n_active,) local polarisation: for each active agent, |v_i + sum_j v_j| / (1 + n_i)
    over its n_i active neighbours closer than ``radius_m`` (every direction, no blind cone);
    NaN for an agent with none. A cell list of ``radius_m`` cells: O(N) for a bounded density."""
    p = _kernels.as_f64(pos_ned)
    idx = np.flatnonzero(_active(len(p), active))
    out = np.empty(len(idx))
    if radius_m <= 0:
        out[:] = np.nan
        return out
    h = _kernels.as_f64(heading_ned)
    unit_h = np.empty_like(h)
    _kernels.unit_rows(h, np.tile([1.0, 0.0, 0.0], (len(h), 1)) if len(h) else h, unit_h)
    _kernels.local_order(p, unit_h, idx, float(radius_m), out)
    return out
