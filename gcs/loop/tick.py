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

from dataclasses import dataclass

import numpy as np

from gcs import swarm
from gcs.influence import influence_field
from gcs.safety import SafetyConfig, SafetyResult, apply_safety
from gcs.types import ControllerPair, CouzinParams, Environment, SwarmState, Tuning

__all__ = ["TickInput", "TickOutput", "compute_tick", "initial_heading"]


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
        u = np.asarray(influence_field(pos, vel, inp.pair, inp.tuning), dtype=float)
        u = np.where(members[:, None], u, 0.0)
    else:
        u = np.zeros((n, 3))
    if n and members.any():
        state = SwarmState(pos, heading, members, inp.t_s)
        result = swarm.step(state, inp.params, inp.environment, rng,
                            u_ned=u if inp.pair is not None else None, alpha=inp.tuning.alpha)
        new_heading = np.array(result.state.heading_ned)
        desired = np.array(result.desired_ned)
        steered = np.array(result.steered_ned)
        alpha_u = np.array(result.alpha_u_ned)
        autonomy = swarm.autonomy_share(desired, alpha_u, members)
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
    return TickOutput(new_heading, u, desired, alpha_u, autonomy, steered, vel_cmd, vel_sp, yaw, safe)
