"""The impedance-control-inspired influence law (seed paper, section 3.2).

Per hand-held controller, a plane through ``x_c`` with unit normal ``n`` moving at ``v_c``,
agent ``i`` at ``x_i`` moving at ``v_i`` receives (eq. 7, ``controller_final``, with eq. 6's
``f_K`` and ``f_B`` read along the normal)::

    u_i = s * [ B (f_B(n . (v_i - v_c)) n) + K (f_K(n . (x_i - x_c)) n) ]

with ``s = -1`` for the restoring form (our default: it *compensates* the normal displacement
and normal relative velocity, as the paper's text describes) or ``s = +1`` for the sign as
printed. The two hands add (``u_i = u_left + u_right``) and the swarm's direction becomes
``d_i' = d_i + alpha u_i`` (eq. 5). Units: K in 1/m, B in s/m, so u is dimensionless.

The paper's f_K and f_B are the identity (``x``). Ours saturate at a stroke, as a real spring
and damper do at the end of their travel (docs/maths.md, "A spring with a stroke")::

    f_K(x) = l tanh(x / l)        f_B(v) = v_s tanh(v / v_s)

linear within the stroke (the paper's law there), bounded beyond it: the push an agent far
from the plane gets is ``alpha K l`` (plus ``alpha B v_s``), so alpha still scales every push
and the spring's gradient across the swarm lives only within ``l`` of the plane.
``stroke_m = None`` (or ``stroke_speed_m_s = None``) keeps that term linear, as printed.
``damping_on = "centroid"``: the damper acts on the swarm's mean velocity for every agent (a
uniform macroscopic damper) instead of each agent's own (eq. 7). ``u_max`` remains an optional
authority limit on ``|alpha u_i|`` (direction kept).

Every agent's ``bound`` flag says whether a bound changed its term by a noticeable amount:
its normal offset beyond the stroke (``|x| > l``, where tanh has given up 24 % of the linear
value), its normal speed beyond the stroke speed, or the cap scaling it down. A run's
``bound_bind_fraction`` is the share of influenced agent-ticks so flagged.

A hand that is not tracked or not engaged contributes nothing; a fading hand contributes in
proportion to its ``weight`` (see ``ControllerPose.active_weight``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.types import ControllerPair, ControllerPose, DampingOn, InfluenceSign, Tuning

__all__ = ["InfluenceField", "hand_influence", "hand_terms", "influence_field", "influence_terms", "limit_influence", "stroke"]


def _sign(tuning: Tuning) -> float:
    return -1.0 if tuning.sign is InfluenceSign.RESTORING else 1.0


def stroke(x: np.ndarray, length: float | None) -> tuple[np.ndarray, np.ndarray]:
    """(l tanh(x / l), |x| > l) elementwise; (x, False) without a stroke (None)."""
    x = np.asarray(x, dtype=float)
    if length is None:
        return x, np.zeros(x.shape, dtype=bool)
    return length * np.tanh(x / length), np.abs(x) > length


@dataclass(frozen=True, eq=False)
class InfluenceField:
    """u_i for every agent (before the gain alpha) and which agents a bound binds."""

    u_ned: np.ndarray  # (N,3)
    bound: np.ndarray  # (N,) bool


def hand_influence(pos_ned: np.ndarray, vel_ned: np.ndarray, hand: ControllerPose, tuning: Tuning,
                   members: np.ndarray | None = None) -> np.ndarray:
    """(N,3) influence of one controller plane on every agent (zero if the hand is inactive)."""
    return hand_terms(pos_ned, vel_ned, hand, tuning, members)[0]


def hand_terms(pos_ned: np.ndarray, vel_ned: np.ndarray, hand: ControllerPose, tuning: Tuning,
               members: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """((N,3) influence of one controller plane on every agent, (N,) bound flags); zeros if
    the hand is inactive. ``members`` (default all) are the agents whose mean velocity the
    centroid damper uses."""
    pos = np.asarray(pos_ned, dtype=float).reshape(-1, 3)
    vel = np.asarray(vel_ned, dtype=float).reshape(-1, 3)
    weight = hand.active_weight
    if weight == 0.0:
        return np.zeros_like(pos), np.zeros(len(pos), dtype=bool)
    n = hand.normal_ned
    if tuning.damping_on is DampingOn.CENTROID:
        mem = np.ones(len(vel), dtype=bool) if members is None else np.asarray(members, dtype=bool)
        mean_vel = vel[mem].mean(axis=0) if mem.any() else np.zeros(3)
        vel = np.broadcast_to(mean_vel, vel.shape)
    offset_m, off_bound = stroke((pos - hand.pos_ned) @ n, tuning.stroke_m)  # (N,) along the normal
    rel_m_s, rel_bound = stroke((vel - hand.vel_ned) @ n, tuning.stroke_speed_m_s)
    # B (a n) for every row a: rows times B transposed
    damping = np.outer(rel_m_s, n) @ tuning.B.T
    stiffness = np.outer(offset_m, n) @ tuning.K.T
    return (_sign(tuning) * weight) * (damping + stiffness), off_bound | rel_bound


def influence_terms(pos_ned: np.ndarray, vel_ned: np.ndarray, pair: ControllerPair, tuning: Tuning,
                    members: np.ndarray | None = None) -> InfluenceField:
    """u_i = u_left + u_right for every agent (before the gain alpha), limited so that
    ``|alpha u_i| <= tuning.u_max`` when the limit is set, and the bound flags."""
    u_l, b_l = hand_terms(pos_ned, vel_ned, pair.left, tuning, members)
    u_r, b_r = hand_terms(pos_ned, vel_ned, pair.right, tuning, members)
    u, capped = limit_influence(u_l + u_r, tuning, with_flags=True)
    return InfluenceField(u, b_l | b_r | capped)


def influence_field(pos_ned: np.ndarray, vel_ned: np.ndarray, pair: ControllerPair, tuning: Tuning,
                    members: np.ndarray | None = None) -> np.ndarray:
    """(N,3) u_i of ``influence_terms`` alone."""
    return influence_terms(pos_ned, vel_ned, pair, tuning, members).u_ned


def limit_influence(u: np.ndarray, tuning: Tuning, with_flags: bool = False):  # -> ndarray | (ndarray, ndarray)
    """``u`` with every row scaled down so that ``|alpha u_i| <= u_max`` (unchanged without a
    limit); ``with_flags``: also the (N,) rows that were scaled."""
    if tuning.u_max is None or tuning.alpha == 0.0:
        return (u, np.zeros(len(u), dtype=bool)) if with_flags else u
    norm = tuning.alpha * np.linalg.norm(u, axis=1, keepdims=True)
    scale = np.minimum(1.0, tuning.u_max / np.maximum(norm, 1e-300))
    out = u * scale
    return (out, scale[:, 0] < 1.0) if with_flags else out
