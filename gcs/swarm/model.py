"""The Couzin model on (N,3) arrays: desired directions, turning, one synchronous step.

Equations: the seed paper's (1)-(4) with the details of Couzin et al. (2002); see
docs/swarm.md for every choice made where the papers leave room.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.swarm import _kernels
from gcs.swarm.obstacles import avoid_obstacles, turn_range_m
from gcs.types import NOISE_ORDERS, CouzinParams, Environment, SwarmState

__all__ = ["ALLPAIRS_MAX_N", "StepResult", "couzin_directions", "step", "turn_toward"]

# "auto" uses the all-pairs kernel up to this many active agents, the cell list above it
# (the cross-over measured by ``swarmgcs bench swarm``; both give bit-identical results).
ALLPAIRS_MAX_N = 200

_METHODS = ("auto", "allpairs", "celllist")
_NO_NOISE = np.zeros((0, 3))


_f64 = _kernels.as_f64
_mask = _kernels.as_bool


def couzin_directions(
    pos_ned: np.ndarray,
    heading_ned: np.ndarray,
    active: np.ndarray | None,
    params: CouzinParams,
    method: str = "auto",
) -> np.ndarray:
    """(N,3) desired directions d_i(t+tau), the seed's eq. (4) over eqs. (1)-(3).

    Unit vectors with ``params.normalise_desired`` (Couzin 2002); otherwise the sums as the
    seed prints them, whose length grows with the number of neighbours (the previous heading,
    when it is kept, is unit either way).

    Repulsion (distance < r_r) overrides everything; otherwise orientation alone, attraction
    alone, or 0.5*(d_o/|d_o| + d_a/|d_a|); the previous heading when nothing is seen (or the
    terms cancel exactly). Neighbours in the blind cone behind the agent (outside
    ``fov_deg``) are not seen, in any zone. Inactive agents are neither seen nor updated:
    their row is their own (unit) heading. ``method`` only changes the neighbour search.
    """
    return _directions(pos_ned, heading_ned, active, params, method, 0.0)[0]


def _directions(pos_ned, heading_ned, active, params: CouzinParams, method: str,
                close_m: float) -> tuple[np.ndarray, int]:
    """``couzin_directions`` and the number of active pairs closer than close_m (<= r_a),
    which the neighbour scan counts on the way."""
    pos = _f64(pos_ned)
    head = _f64(heading_ned)
    n = pos.shape[0]
    act = _mask(active, n)
    out = np.empty((n, 3))
    if n == 0:
        return out, 0
    if method == "auto":
        method = "allpairs" if n <= ALLPAIRS_MAX_N or int(act.sum()) <= ALLPAIRS_MAX_N else "celllist"
    see_all = params.fov_deg >= 360.0
    cos_half = math.cos(math.radians(params.fov_deg) / 2.0)
    args = (pos, head, act, params.r_r**2, params.r_o**2, params.r_a**2, cos_half, see_all,
            bool(params.include_self_in_orientation), bool(params.normalise_desired), float(close_m) * float(close_m), out)
    if method == "allpairs":
        close = _kernels.couzin_allpairs(*args)
    elif method == "celllist":
        close = _kernels.couzin_celllist(*args)
    else:
        raise ValueError(f"couzin_directions method must be one of {_METHODS}, got {method!r}")
    return out, int(close)


def turn_toward(
    heading_ned: np.ndarray,
    desired_ned: np.ndarray,
    max_turn_rad: float,
    noise_sd_rad: float,
    rng: np.random.Generator | None,
    active: np.ndarray | None = None,
    noise_order: str = "before_turn",
) -> np.ndarray:
    """(N,3) unit headings: each turned toward its desired direction by at most max_turn_rad.

    The turn is in the plane of heading and desired (a desired direction exactly behind turns
    about a fixed perpendicular; a zero or non-finite desired direction means the heading).
    Angular noise is a deflection by angle ~ N(0, noise_sd_rad) toward a uniformly random
    perpendicular direction (a rotation about a random perpendicular axis), the spherically
    wrapped Gaussian of Couzin et al. (2002). ``noise_order = "before_turn"`` (Couzin 2002)
    deflects the desired direction and then limits the turn, so no step turns more than
    max_turn_rad; ``"after_turn"`` deflects the turned heading. The generator draws one
    (N,3) standard-normal block per call when noise_sd_rad > 0 and nothing otherwise.
    Inactive rows keep their heading (the noise block is drawn for all rows regardless).
    """
    if noise_order not in NOISE_ORDERS:
        raise ValueError(f"turn_toward noise_order must be one of {NOISE_ORDERS}, got {noise_order!r}")
    head = _f64(heading_ned)
    desired = _f64(desired_ned)
    n = head.shape[0]
    if noise_sd_rad > 0.0:
        if rng is None:
            raise ValueError("turn_toward needs an rng when noise_sd_rad > 0")
        noise = rng.standard_normal((n, 3))
    else:
        noise = _NO_NOISE
    out = np.empty((n, 3))
    _kernels.turn(head, desired, _mask(active, n), float(max_turn_rad), noise, float(noise_sd_rad),
                  noise_order == "before_turn", out)
    return out


@dataclass(frozen=True, eq=False)
class StepResult:
    """One step: the new state, d_i (before influence), the influence added, the direction steered to.

    ``desired_ned`` is d_i on the scale the model adds the influence to (unit, or the
    unnormalised sums of eqs. 1-4 with ``CouzinParams.normalise_desired`` False), and
    ``alpha_u_ned`` is the alpha*u_i that was added to it (zeros when none was), so that
    ``autonomy_share(desired_ned, alpha_u_ned, active)`` measures how much of d_i' is the
    agent's own.
    """

    state: SwarmState
    desired_ned: np.ndarray  # (N,3) d_i from the social rules alone
    steered_ned: np.ndarray  # (N,3) unit, after influence and obstacle avoidance
    alpha_u_ned: np.ndarray  # (N,3) alpha * u_i as added to d_i (zeros without influence)
    # pairs of active agents closer than env.min_separation_m in the state stepped *from*, as
    # ``safety_events`` counts them, found by the neighbour scan; None when the separation is
    # beyond r_a (the scan does not reach it)
    close_pairs_before: int | None = None


def step(
    state: SwarmState,
    params: CouzinParams,
    env: Environment,
    rng: np.random.Generator,
    u_ned: np.ndarray | None = None,
    alpha: float = 0.0,
) -> StepResult:
    """Advance the swarm by one synchronous step of tau_s seconds.

    d = couzin_directions; d' = d + alpha*u (seed eq. 5); d'' = avoid_obstacles(d'), told
    the turning room the agents need (``turn_range_m``) so that they react in time;
    heading' = turn_toward(heading, d''); pos' = pos + speed*tau*heading'; t += tau.
    Inactive agents keep position and heading. With alpha == 0 or u None, d' is d itself, so
    the result is bit-identical to a run without influence. The neighbour scan also counts the
    pairs closer than ``env.min_separation_m`` in ``state`` (``close_pairs_before``), which a
    recorder can take instead of counting them again.
    """
    # one writable copy of each (the state's arrays are read-only; the kernels take one kind)
    pos = _f64(state.pos_ned)
    head = _f64(state.heading_ned)
    act = _mask(state.active, pos.shape[0])
    sep_m = float(env.min_separation_m)
    counted = 0.0 <= sep_m <= params.r_a  # the neighbour scan reaches every such pair
    desired, close_pairs = _directions(pos, head, act, params, "auto", sep_m if counted else 0.0)
    if u_ned is not None and alpha != 0.0:
        u = np.asarray(u_ned, dtype=np.float64)
        if u.shape != pos.shape:
            raise ValueError(f"step: u_ned must have shape {pos.shape}, got {u.shape}")
        alpha_u = alpha * u
        influenced = desired + alpha_u
    else:
        alpha_u = np.zeros_like(desired)
        influenced = desired
    turn_m = turn_range_m(params.speed_m_s, params.turn_rate_deg_s)
    steered = avoid_obstacles(pos, head, influenced, env, act, turn_m=turn_m)
    turned = turn_toward(head, steered, params.max_turn_rad, params.noise_sd_rad, rng, act, params.noise_order)
    # pos + speed*tau*heading' and SwarmState's normalisation of heading', bit for bit, in one pass
    new_pos = np.empty_like(pos)
    new_head = np.empty_like(pos)
    _kernels.move(pos, turned, act, params.speed_m_s * params.tau_s, new_head, new_pos)
    for a in (desired, steered, alpha_u, new_pos, new_head):
        a.setflags(write=False)
    new_state = SwarmState.unchecked(new_pos, new_head, state.active, state.t_s + params.tau_s)
    return StepResult(new_state, desired, steered, alpha_u, close_pairs if counted else None)
