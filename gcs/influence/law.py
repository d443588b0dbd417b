"""The impedance-control-inspired influence law (seed paper, section 3.2).

Per hand-held controller, a plane through ``x_c`` with unit normal ``n`` moving at ``v_c``,
agent ``i`` at ``x_i`` moving at ``v_i`` receives (eq. 7, ``controller_final``)::

    u_i = s * [ B ((n . (v_i - v_c)) n) + K ((n . (x_i - x_c)) n) ]

with ``s = -1`` for the restoring form (our default: it *compensates* the normal displacement
and normal relative velocity, as the paper's text describes) or ``s = +1`` for the sign as
printed. The two hands add (``u_i = u_left + u_right``) and the swarm's direction becomes
``d_i' = d_i + alpha u_i`` (eq. 5). Units: K in 1/m, B in s/m, so u is dimensionless.

A hand that is not tracked or not engaged contributes nothing; a fading hand contributes in
proportion to its ``weight`` (see ``ControllerPose.active_weight``).

Our addition, not the paper's: with ``Tuning.u_max`` set, each agent's summed ``u_i`` is scaled
down (direction kept) so that ``|alpha u_i| <= u_max``. A plane's term grows with the distance
to it, so across a swarm the spread of ``alpha u_i`` is about ``alpha K`` times the swarm's
extent along the normal; the limit bounds how much of each agent's direction the operator can
take (docs/maths.md, "Limiting the influence").
"""

from __future__ import annotations

import numpy as np

from gcs.types import ControllerPair, ControllerPose, InfluenceSign, Tuning

__all__ = ["hand_influence", "influence_field", "limit_influence"]


def _sign(tuning: Tuning) -> float:
    return -1.0 if tuning.sign is InfluenceSign.RESTORING else 1.0


def hand_influence(pos_ned: np.ndarray, vel_ned: np.ndarray, hand: ControllerPose, tuning: Tuning) -> np.ndarray:
    """(N,3) influence of one controller plane on every agent (zero if the hand is inactive)."""
    pos = np.asarray(pos_ned, dtype=float).reshape(-1, 3)
    vel = np.asarray(vel_ned, dtype=float).reshape(-1, 3)
    weight = hand.active_weight
    if weight == 0.0:
        return np.zeros_like(pos)
    n = hand.normal_ned
    normal_offset_m = (pos - hand.pos_ned) @ n  # (N,) signed distance to the plane
    normal_rel_speed_m_s = (vel - hand.vel_ned) @ n  # (N,) relative speed along the normal
    # B (a n) for every row a: rows times B transposed
    damping = np.outer(normal_rel_speed_m_s, n) @ tuning.B.T
    stiffness = np.outer(normal_offset_m, n) @ tuning.K.T
    return (_sign(tuning) * weight) * (damping + stiffness)


def influence_field(pos_ned: np.ndarray, vel_ned: np.ndarray, pair: ControllerPair, tuning: Tuning) -> np.ndarray:
    """(N,3) u_i = u_left + u_right for every agent (before the gain alpha), limited so that
    ``|alpha u_i| <= tuning.u_max`` when the limit is set."""
    u = hand_influence(pos_ned, vel_ned, pair.left, tuning) + hand_influence(pos_ned, vel_ned, pair.right, tuning)
    return limit_influence(u, tuning)


def limit_influence(u: np.ndarray, tuning: Tuning) -> np.ndarray:
    """``u`` with every row scaled down so that ``|alpha u_i| <= u_max`` (unchanged without a limit)."""
    if tuning.u_max is None or tuning.alpha == 0.0:
        return u
    norm = tuning.alpha * np.linalg.norm(u, axis=1, keepdims=True)
    scale = np.minimum(1.0, tuning.u_max / np.maximum(norm, 1e-300))
    return u * scale
