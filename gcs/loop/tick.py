"""One tick of the control law, as a pure function: fleet arrays in, velocity setpoints out.

    members  = healthy vehicles in the swarm (the rest are not neighbours of anyone)
    u        = influence_field(pos, vel, pair, tuning)               (gcs.influence)
    heading' = swarm.step(SwarmState(pos, heading, members), ...)     (gcs.swarm, Couzin + u)
    v_cmd    = speed * heading'
    v_sp     = apply_safety(pos, v_cmd, ...)                          (gcs.safety; reports
               dead-reckoned by their age, separation widened by the measured loss)
    yaw_sp   = atan2(v_sp east, v_sp north), turned from the last yaw by at most
               ``yaw_rate_max_rad_s * dt`` (kept when v_sp is nearly vertical: a heading that is
               mostly up or down has a meaningless, jumpy horizontal direction)

The model's headings persist across ticks (the measured positions replace the model's own).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs import swarm
from gcs.influence import influence_terms
from gcs.loop._tick_kernel import HAND_COLS, tick_kernel
from gcs.safety import SafetyConfig, SafetyResult, apply_safety
from gcs.safety.filters import tick_constants as safety_constants
from gcs.swarm._kernels import as_bool, as_f64
from gcs.swarm.model import ALLPAIRS_MAX_N, TURN_EPS_RAD
from gcs.swarm.obstacles import environment_tables, turn_radius_m
from gcs.types import ControllerPair, CouzinParams, DampingOn, Environment, InfluenceSign, SwarmState, Tuning

__all__ = ["TickInput", "TickMetrics", "TickOutput", "compute_tick", "compute_tick_fused", "initial_heading"]


@dataclass(frozen=True, slots=True, eq=False)
class TickInput:
    pos_ned: np.ndarray  # (N,3) world NED, finite where ``present``
    vel_ned: np.ndarray  # (N,3)
    present: np.ndarray  # (N,) bool: position known (avoided by the separation filter)
    members: np.ndarray  # (N,) bool: in the swarm this tick
    heading_ned: np.ndarray  # (N,3) unit: the model's headings from the last tick
    yaw_rad: np.ndarray  # (N,) last yaw setpoints
    pair: ControllerPair | None
    tuning: Tuning
    params: CouzinParams
    environment: Environment
    safety: SafetyConfig
    t_s: float
    dt_s: float = 0.1  # time since the last tick (for the yaw-rate limit)
    yaw_rate_max_rad_s: float = 1.5708  # 90 deg/s
    report_age_s: np.ndarray | None = None  # (N,) age of each position report (safety dead-reckons it)
    loss: np.ndarray | None = None  # (N,) measured link loss (safety widens the separation with it)


@dataclass(frozen=True, slots=True, eq=False)
class TickOutput:
    heading_ned: np.ndarray  # (N,3) new model headings
    u_ned: np.ndarray  # (N,3) influence (zeros without a pair)
    desired_ned: np.ndarray  # (N,3) d_i from the social rules alone (on the model's scale)
    alpha_u_ned: np.ndarray  # (N,3) alpha * u_i as the model added it to d_i (zeros without influence)
    autonomy_share: float  # mean over members of |d_i| / (|d_i| + |alpha u_i|) (gcs.swarm.autonomy_share)
    steered_ned: np.ndarray  # (N,3) after influence and obstacles
    vel_cmd_ned: np.ndarray  # (N,3) before safety
    vel_sp_ned: np.ndarray  # (N,3) after safety (zeros for non-members)
    yaw_sp_rad: np.ndarray  # (N,)
    safety: SafetyResult
    bound: np.ndarray | None = None  # (N,) bool: a bound of the influence law binds (gcs.influence)
    zone_counts: np.ndarray | None = None  # (N,3) int: n_r, n_o, n_a seen by each member
    wall_repelled: np.ndarray | None = None  # (N,) bool: a solid is the member's repulsion neighbour
    turn_cos: np.ndarray | None = None  # (N,) turn agreement with the operator-free turn (NaN: none)


def initial_heading(vel_ned: np.ndarray, yaw_rad: np.ndarray) -> np.ndarray:
    """A heading for vehicles joining the swarm: along their velocity if they move (> 0.3 m/s
    horizontally), else along their yaw, level."""
    v = np.asarray(vel_ned, dtype=float)
    yaw = np.nan_to_num(np.asarray(yaw_rad, dtype=float))
    h = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=1)
    moving = np.nan_to_num(np.hypot(v[:, 0], v[:, 1])) > 0.3
    if moving.any():
        vm = v[moving]
        h[moving] = vm / np.linalg.norm(vm, axis=1, keepdims=True)
    return h


def compute_tick(inp: TickInput, rng: np.random.Generator) -> TickOutput:
    n = len(inp.pos_ned)
    members = np.asarray(inp.members, dtype=bool) & np.asarray(inp.present, dtype=bool)
    pos = np.where(np.isfinite(inp.pos_ned), inp.pos_ned, 0.0)
    vel = np.where(np.isfinite(inp.vel_ned), inp.vel_ned, 0.0)
    heading = np.array(inp.heading_ned, dtype=float)
    bad = ~np.isfinite(heading).all(axis=1) | (np.linalg.norm(heading, axis=1) < 1e-9)
    heading[bad] = [1.0, 0.0, 0.0]
    if inp.pair is not None and n:
        field = influence_terms(pos, vel, inp.pair, inp.tuning, members)
        u = np.where(members[:, None], field.u_ned, 0.0)
        bound = field.bound & members
    else:
        u = np.zeros((n, 3))
        bound = np.zeros(n, dtype=bool)
    counts = np.zeros((n, 3), dtype=np.int64)
    repelled = np.zeros(n, dtype=bool)
    turn_cos = np.full(n, np.nan)
    if n and members.any():
        state = SwarmState(pos, heading, members, inp.t_s)
        influencing = inp.pair is not None and inp.tuning.alpha != 0.0
        result = swarm.step(state, inp.params, inp.environment, rng,
                            u_ned=u if inp.pair is not None else None, alpha=inp.tuning.alpha,
                            gate_repulsion=inp.tuning.gate_repulsion, counterfactual=influencing)
        new_heading = np.array(result.state.heading_ned)
        desired = np.array(result.desired_ned)
        steered = np.array(result.steered_ned)
        alpha_u = np.array(result.alpha_u_ned)
        autonomy = swarm.autonomy_share(desired, alpha_u, members)
        counts, repelled = np.array(result.zone_counts), np.array(result.wall_repelled)
        if result.turn_cos is not None:
            turn_cos = np.array(result.turn_cos)
    else:
        new_heading, desired, steered = heading, np.zeros((n, 3)), np.zeros((n, 3))
        alpha_u, autonomy = np.zeros((n, 3)), float("nan")
    vel_cmd = np.where(members[:, None], new_heading * inp.params.speed_m_s, 0.0)
    safe = apply_safety(pos, vel_cmd, inp.environment, inp.safety, commanded=members, present=inp.present,
                        vel_meas_ned=vel, report_age_s=inp.report_age_s, loss=inp.loss)
    vel_sp = np.where(members[:, None], safe.vel_ned, 0.0)
    horiz = np.hypot(vel_sp[:, 0], vel_sp[:, 1])
    yaw_prev = np.nan_to_num(np.asarray(inp.yaw_rad, dtype=float))
    want = np.where(horiz > 0.5, np.arctan2(vel_sp[:, 1], vel_sp[:, 0]), yaw_prev)
    step = (want - yaw_prev + np.pi) % (2 * np.pi) - np.pi  # shortest way round
    max_step = inp.yaw_rate_max_rad_s * inp.dt_s
    yaw = (yaw_prev + np.clip(step, -max_step, max_step) + np.pi) % (2 * np.pi) - np.pi
    return TickOutput(new_heading, u, desired, alpha_u, autonomy, steered, vel_cmd, vel_sp, yaw, safe, bound, counts,
                      repelled, turn_cos)


@dataclass(frozen=True, slots=True)
class TickMetrics:
    """The snapshot's order parameters, over the loop's members (``SwarmLoop``'s, before the
    law drops the ones without a position), and the closest pair of present vehicles."""

    polarisation: float  # gcs.swarm.polarisation(heading', members); NaN without members
    milling: float  # gcs.swarm.milling(nan_to_num(pos), heading', members); NaN below two members
    min_separation_m: float  # min of gcs.swarm.nearest_neighbour_distances(nan_to_num(pos), present); inf below two


_NO_NOISE = np.zeros((0, 3))
_EMPTY_1 = np.zeros(0)
_CONSTANTS: dict[tuple[int, int, int, int], tuple[object, tuple]] = {}


def _constants(inp: TickInput) -> tuple:
    """The kernel's parameters that change only with the tuning, the model, the environment or
    the safety configuration (all immutable): built once per combination, found by identity."""
    key = (id(inp.tuning), id(inp.params), id(inp.environment), id(inp.safety))
    hit = _CONSTANTS.get(key)
    owners = (inp.tuning, inp.params, inp.environment, inp.safety)
    if hit is not None and all(a is b for a, b in zip(hit[0], owners, strict=True)):  # type: ignore[arg-type]
        return hit[1]
    t, p, env, cfg = owners
    planes, _, boxes = environment_tables(env)  # the obstacles: limit planes and solids (line of sight)
    couzin = (p.r_r ** 2, p.r_o ** 2, p.r_a ** 2, math.cos(math.radians(p.fov_deg) / 2.0), p.fov_deg >= 360.0,
              bool(p.include_self_in_orientation), bool(p.normalise_desired))
    influence = (np.ascontiguousarray(t.B, dtype=np.float64), np.ascontiguousarray(t.K, dtype=np.float64),
                 -1.0 if t.sign is InfluenceSign.RESTORING else 1.0, float(t.alpha),
                 math.nan if t.u_max is None else float(t.u_max),
                 math.nan if t.stroke_m is None else float(t.stroke_m),
                 math.nan if t.stroke_speed_m_s is None else float(t.stroke_speed_m_s),
                 t.damping_on is DampingOn.CENTROID, bool(t.gate_repulsion))
    motion = (planes, boxes, float(turn_radius_m(p.speed_m_s, p.turn_rate_deg_s)), float(env.wall_margin_m),
              float(p.max_turn_rad))
    value = (influence, couzin, motion, float(p.noise_sd_rad), p.noise_order == "before_turn", float(p.speed_m_s),
             safety_constants(env, cfg))
    if len(_CONSTANTS) > 64:
        _CONSTANTS.clear()
    _CONSTANTS[key] = (owners, value)
    return value


def _hands(pair: ControllerPair) -> np.ndarray:
    rows = np.empty((2, HAND_COLS))
    for row, hand in zip(rows, pair, strict=True):
        row[0] = hand.active_weight
        row[1:4] = hand.pos_ned
        row[4:7] = hand.vel_ned
        row[7:10] = hand.normal_ned
    return rows


def compute_tick_fused(inp: TickInput, rng: np.random.Generator, loop_members: np.ndarray) -> tuple[TickOutput, TickMetrics]:
    """``compute_tick`` and the snapshot's metrics in one compiled call (``_tick_kernel``):
    the same result (to the last bits of the influence term, see there), the same draws from
    ``rng``. ``loop_members`` are the loop's members (``inp.members``; the metrics are over
    them, the law over those of them that are present). Inputs must be (N,3)/(N,) float64 and
    bool arrays; ``report_age_s`` and ``loss`` may be None."""
    n = len(inp.pos_ned)
    influence, couzin, motion, noise_sd, noise_first, speed, safety = _constants(inp)
    # writable C arrays (copies of the Fleet's read-only ones): one specialisation of the kernel
    pos = as_f64(inp.pos_ned)
    members = as_bool(loop_members, n)
    present = as_bool(inp.present, n)
    law_members = members & present
    any_member = bool(law_members.any())
    if noise_sd > 0.0 and any_member:
        noise = rng.standard_normal((n, 3))  # as turn_toward draws it
    else:
        noise = _NO_NOISE
    active = int(law_members.sum()) if n > ALLPAIRS_MAX_N else 0
    use_celllist = active > ALLPAIRS_MAX_N  # couzin_directions' "auto"
    has_pair = inp.pair is not None and n > 0
    hands = _hands(inp.pair) if has_pair else _NO_NOISE  # type: ignore[arg-type]
    age = inp.report_age_s
    loss = inp.loss
    heading, u, desired, alpha_u, steered, vel_cmd, safe_vel, vel_sp = (np.empty((n, 3)) for _ in range(8))
    yaw = np.empty(n)
    turn_cos = np.empty(n)
    counts = np.empty((n, 3), dtype=np.int64)
    fence, sep, spd, outside, bound, repelled = (np.empty(n, dtype=np.bool_) for _ in range(6))
    metrics = np.empty(6)
    tick_kernel(pos, as_f64(inp.vel_ned), present, members, as_f64(inp.heading_ned), as_f64(inp.yaw_rad),
                has_pair, hands, *influence, *couzin, use_celllist, *motion, noise, noise_sd, noise_first, speed,
                TURN_EPS_RAD, _EMPTY_1 if age is None else as_f64(age), age is not None,
                _EMPTY_1 if loss is None else as_f64(loss), loss is not None,
                *safety, float(inp.yaw_rate_max_rad_s * inp.dt_s),
                heading, u, desired, alpha_u, steered, vel_cmd, safe_vel, vel_sp, yaw, fence, sep, spd, outside,
                bound, counts, repelled, turn_cos, metrics)
    safe_vel.setflags(write=False)  # as apply_safety returns it
    safe = SafetyResult(safe_vel, fence, sep, spd, outside, float(metrics[1]))
    out = TickOutput(heading, u, desired, alpha_u, float(metrics[0]), steered, vel_cmd, vel_sp, yaw, safe, bound,
                     counts, repelled, turn_cos)
    return out, TickMetrics(float(metrics[2]), float(metrics[3]), float(metrics[4]))
