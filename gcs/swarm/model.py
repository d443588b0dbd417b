"""The Couzin model on (N,3) arrays: desired directions, turning, one synchronous step.

Equations: the seed paper's (1)-(4) with the details of Couzin et al. (2002); see
docs/swarm.md for every choice made where the papers leave room.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.swarm import _kernels
from gcs.swarm._kernels import walls as _walls
from gcs.swarm.obstacles import environment_tables, turn_radius_m
from gcs.types import NOISE_ORDERS, CouzinParams, Environment, SwarmState

__all__ = ["ALLPAIRS_MAX_N", "StepResult", "couzin_directions", "step", "turn_toward"]

# "auto" uses the all-pairs kernel up to this many active agents, the cell list above it
# (the cross-over measured by ``swarmgcs bench swarm``; both give bit-identical results).
ALLPAIRS_MAX_N = 200

_METHODS = ("auto", "allpairs", "celllist")
_NO_NOISE = np.zeros((0, 3))
_NO_SOLIDS = np.zeros((0, 4))
_NO_COUNTS = np.zeros((0, 3), dtype=np.int64)


_f64 = _kernels.as_f64
_mask = _kernels.as_bool


def couzin_directions(
    pos_ned: np.ndarray,
    heading_ned: np.ndarray,
    active: np.ndarray | None,
    params: CouzinParams,
    method: str = "auto",
    env: Environment | None = None,
) -> np.ndarray:
    """(N,3) desired directions d_i(t+tau), the seed's eq. (4) over eqs. (1)-(3).

    Unit vectors with ``params.normalise_desired`` (Couzin 2002); otherwise the sums as the
    seed prints them, whose length grows with the number of neighbours (the previous heading,
    when it is kept, is unit either way).

    Repulsion (distance < r_r) overrides everything; otherwise orientation alone, attraction
    alone, or 0.5*(d_o/|d_o| + d_a/|d_a|); the previous heading when nothing is seen (or the
    terms cancel exactly). Neighbours in the blind cone behind the agent (outside
    ``fov_deg``) are not seen, in any zone, nor are neighbours behind a solid of ``env``
    (line of sight through the walls' columns). Inactive agents are neither seen nor updated:
    their row is their own (unit) heading. ``method`` only changes the neighbour search. The
    walls' own repulsion is ``step``'s (``wall_repulsion``), not this function's.
    """
    return _directions(pos_ned, heading_ned, active, params, method, 0.0, _solids(env))[0]


def _solids(env: Environment | None) -> np.ndarray:
    return _NO_SOLIDS if env is None or not env.walls else environment_tables(env)[2]


def _directions(pos_ned, heading_ned, active, params: CouzinParams, method: str,
                close_m: float, solids: np.ndarray, counts: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """``couzin_directions`` and the number of active pairs closer than close_m (<= r_a),
    which the neighbour scan counts on the way; ``counts`` (N,3) int64, when given, receives
    each agent's n_r, n_o, n_a."""
    pos = _f64(pos_ned)
    head = _f64(heading_ned)
    n = pos.shape[0]
    act = _mask(active, n)
    out = np.empty((n, 3))
    if counts is None:
        counts = _NO_COUNTS
    elif n:
        counts[:] = 0
    if n == 0:
        return out, 0
    if method == "auto":
        method = "allpairs" if n <= ALLPAIRS_MAX_N or int(act.sum()) <= ALLPAIRS_MAX_N else "celllist"
    see_all = params.fov_deg >= 360.0
    cos_half = math.cos(math.radians(params.fov_deg) / 2.0)
    args = (pos, head, act, params.r_r**2, params.r_o**2, params.r_a**2, cos_half, see_all,
            bool(params.include_self_in_orientation), bool(params.normalise_desired), float(close_m) * float(close_m),
            solids, out, counts)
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
    unnormalised sums of eqs. 1-4 with ``CouzinParams.normalise_desired`` False), the walls'
    top-priority repulsion included, and ``alpha_u_ned`` is the alpha*u_i that was added to it
    (zeros when none was; after the repulsion gate and with its part into a nearby face shed),
    so that ``autonomy_share(desired_ned, alpha_u_ned, active)`` measures how much of d_i' is
    the agent's own.
    """

    state: SwarmState
    desired_ned: np.ndarray  # (N,3) d_i from the social rules and the walls alone
    steered_ned: np.ndarray  # (N,3) unit: d' = d + alpha*u, the direction the heading turns toward
    alpha_u_ned: np.ndarray  # (N,3) alpha * u_i as added to d_i (zeros without influence)
    # pairs of active agents closer than env.min_separation_m in the state stepped *from*, as
    # ``safety_events`` counts them, found by the neighbour scan; None when the separation is
    # beyond r_a (the scan does not reach it)
    close_pairs_before: int | None = None
    zone_counts: np.ndarray | None = None  # (N,3) int: the n_r, n_o, n_a each agent saw (line of sight kept)
    wall_repelled: np.ndarray | None = None  # (N,) bool: a solid was a repulsion neighbour (d_i is its repulsion)
    # (N,) cosine between the heading change made and the one the same agent would have made
    # from the same state and noise draw without the influence; NaN where either change is
    # below TURN_EPS_RAD or no influence was added (``step(..., counterfactual=True)`` only)
    turn_cos: np.ndarray | None = None


# a heading change below this (rad) has no direction worth comparing (turn_agreement)
TURN_EPS_RAD = 1e-6


def _turn_with(head, steered, act, params: CouzinParams, noise: np.ndarray) -> np.ndarray:
    out = np.empty_like(head)
    _kernels.turn(head, steered, act, float(params.max_turn_rad), noise, float(params.noise_sd_rad),
                  params.noise_order == "before_turn", out)
    return out


def turn_cosines(heading_ned: np.ndarray, turned_ned: np.ndarray, turned_alone_ned: np.ndarray,
                 active: np.ndarray) -> np.ndarray:
    """(N,) cos between (turned - heading) and (turned_alone - heading) per active agent; NaN
    where either change is shorter than TURN_EPS_RAD or the agent is inactive."""
    h = heading_ned / np.linalg.norm(heading_ned, axis=1, keepdims=True)
    a = turned_ned - h
    b = turned_alone_ned - h
    na = np.linalg.norm(a, axis=1)
    nb = np.linalg.norm(b, axis=1)
    ok = np.asarray(active, dtype=bool) & (na >= TURN_EPS_RAD) & (nb >= TURN_EPS_RAD)
    out = np.full(len(h), np.nan)
    out[ok] = np.einsum("ij,ij->i", a[ok], b[ok]) / (na[ok] * nb[ok])
    return np.clip(out, -1.0, 1.0)


def step(
    state: SwarmState,
    params: CouzinParams,
    env: Environment,
    rng: np.random.Generator,
    u_ned: np.ndarray | None = None,
    alpha: float = 0.0,
    *,
    gate_repulsion: bool = False,
    counterfactual: bool = False,
) -> StepResult:
    """Advance the swarm by one synchronous step of tau_s seconds.

    d = couzin_directions (no line of sight through the walls' solids); the obstacles'
    top-priority repulsion replaces d_i for an agent within an obstacle's clearance (solids,
    the ground's clearance line, the ceiling, the fence: ``obstacle_repulsion``), and that
    agent gets no influence (the obstacle outranks the operator too); alpha*u, zeroed for
    agents with a repulsion neighbour when ``gate_repulsion`` (Couzin's repulsion priority
    kept under influence), with its component into an obstacle within R + margin of the
    agent removed; d' = d + alpha*u (seed eq. 5); heading' = turn_toward(heading, d');
    pos' = pos + speed*tau*heading'; t += tau. Inactive agents keep position and heading. With alpha == 0 or u None, d' is d
    itself, so the result is bit-identical to a run without influence. The neighbour scan also
    counts the pairs closer than ``env.min_separation_m`` in ``state`` (``close_pairs_before``),
    which a recorder can take instead of counting them again. ``counterfactual``: also turn
    every agent toward d'' computed without the influence, with the same noise draw, and
    report the agreement of the two heading changes (``StepResult.turn_cos``).
    """
    # one writable copy of each (the state's arrays are read-only; the kernels take one kind)
    pos = _f64(state.pos_ned)
    head = _f64(state.heading_ned)
    n = pos.shape[0]
    act = _mask(state.active, n)
    sep_m = float(env.min_separation_m)
    counted = 0.0 <= sep_m <= params.r_a  # the neighbour scan reaches every such pair
    solids = _solids(env)
    planes = environment_tables(env)[0]
    obstacles = solids.shape[0] > 0 or planes.shape[0] > 0
    counts = np.zeros((n, 3), dtype=np.int64)
    desired, close_pairs = _directions(pos, head, act, params, "auto", sep_m if counted else 0.0, solids, counts)
    radius_m = turn_radius_m(params.speed_m_s, params.turn_rate_deg_s)
    margin_m = float(env.wall_margin_m)
    repelled = np.zeros(n, dtype=np.bool_)
    if obstacles:
        _walls.obstacle_repulsion(pos, head, act, solids, planes, radius_m, margin_m, bool(params.normalise_desired),
                                  desired, repelled)
    influencing = u_ned is not None and alpha != 0.0
    if influencing:
        u = np.asarray(u_ned, dtype=np.float64)
        if u.shape != pos.shape:
            raise ValueError(f"step: u_ned must have shape {pos.shape}, got {u.shape}")
        alpha_u = alpha * u
        if gate_repulsion:
            alpha_u[counts[:, 0] > 0] = 0.0
        if obstacles:
            alpha_u[repelled] = 0.0  # an obstacle as repulsion neighbour outranks the operator too
            _walls.shed_into_faces(pos, act, solids, planes, radius_m + margin_m, alpha_u)
        influenced = desired + alpha_u
    else:
        alpha_u = np.zeros_like(desired)
        influenced = desired
    steered = np.empty_like(influenced)
    _kernels.unit_rows(influenced, head, steered)
    noise = rng.standard_normal((n, 3)) if params.noise_sd_rad > 0.0 else _NO_NOISE  # as turn_toward draws it
    turned = _turn_with(head, steered, act, params, noise)
    turn_cos = None
    if counterfactual:
        if influencing:
            alone_dir = np.empty_like(desired)
            _kernels.unit_rows(desired, head, alone_dir)
            alone = _turn_with(head, alone_dir, act, params, noise)
            turn_cos = turn_cosines(head, turned, alone, act)
        else:
            turn_cos = np.full(n, np.nan)
    # pos + speed*tau*heading' and SwarmState's normalisation of heading', bit for bit, in one pass
    new_pos = np.empty_like(pos)
    new_head = np.empty_like(pos)
    _kernels.move(pos, turned, act, params.speed_m_s * params.tau_s, new_head, new_pos)
    for a in (desired, steered, alpha_u, new_pos, new_head, counts, repelled):
        a.setflags(write=False)
    new_state = SwarmState.unchecked(new_pos, new_head, state.active, state.t_s + params.tau_s)
    return StepResult(new_state, desired, steered, alpha_u, close_pairs if counted else None, counts, repelled,
                      turn_cos)
