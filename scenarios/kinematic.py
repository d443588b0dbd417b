"""The kinematic backend: the swarm model stepped directly, no vehicles, no MAVLink.

It produces the same metrics as the full-stack (sitl) backend, so a scenario can be tuned
here in seconds and then flown for real.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs import swarm
from gcs.influence import influence_terms
from gcs.types import ControllerPair, SwarmState, SwarmView
from scenarios.config import Scenario, ScenarioError
from gcs.loop.metrics import MetricsRecorder, StepDetail, make_recorder

__all__ = ["FROM_SCENARIO", "KinematicResult", "make_operator", "run_kinematic", "spawn_state"]

MAX_TRAJECTORY_AGENTS = 512


def spawn_state(scenario: Scenario, rng: np.random.Generator) -> SwarmState:
    """Agents uniformly in the spawn sphere, kept at least ``r_r`` apart where space allows."""
    n = scenario.n_agents
    radius = scenario.spawn_radius_m
    centre = scenario.spawn_center_ned
    min_gap = min(scenario.couzin.r_r, 0.6 * radius * (np.pi / (6 * max(n, 1))) ** (1 / 3) * 2)
    points: list[np.ndarray] = []
    tries = 0
    while len(points) < n:
        batch = rng.normal(size=(max(64, n), 3))
        batch /= np.linalg.norm(batch, axis=1, keepdims=True)
        batch *= radius * rng.random((len(batch), 1)) ** (1 / 3)
        for p in batch:
            tries += 1
            if len(points) >= n:
                break
            if tries > 200 * n or n > 2000 or not points or np.min(np.linalg.norm(np.array(points) - p, axis=1)) >= min_gap:
                points.append(p)
    pos = centre + np.array(points)
    heading_cfg = scenario.values["spawn.heading_ned"]
    if heading_cfg is None:
        heading = rng.normal(size=(n, 3))
    else:
        base = np.array(heading_cfg, dtype=float)
        if np.linalg.norm(base) == 0:
            base = np.array([1.0, 0.0, 0.0])
        spread = np.radians(scenario.values["spawn.heading_spread_deg"])
        heading = base / np.linalg.norm(base) + np.tan(min(spread, 1.5)) * rng.normal(size=(n, 3)) / np.sqrt(3)
    return SwarmState(pos, heading, np.ones(n, dtype=bool), 0.0)


def make_operator(scenario: Scenario, record_path: Path | None = None):  # -> ControllerSource | None
    """The scenario's operator source (None for ``operator.kind = "none"``), optionally recorded.

    A source that cannot start (no SteamVR, a missing recording) raises ``ScenarioError`` with
    the source's one-line reason.
    """
    kind = scenario.operator.get("kind", "none")
    if kind == "none" and record_path is None:
        return None
    from vr_input import Recorder, SourceUnavailableError, make_source

    try:
        source = make_source(scenario.operator, environment=scenario.environment, seed=scenario.seed)
    except SourceUnavailableError as exc:
        raise ScenarioError(f"{scenario.source}: operator.kind = {kind!r}: {exc}") from None
    return Recorder(source, record_path) if record_path is not None else source


@dataclass(frozen=True, eq=False)
class KinematicResult:
    metrics: dict
    recorder: MetricsRecorder
    final_state: SwarmState


# run_kinematic's ``operator`` default: the scenario's own (make_operator)
FROM_SCENARIO = object()


def run_kinematic(scenario: Scenario, progress: Callable[[float], None] | None = None,
                  record_path: Path | None = None, *, operator: Any = FROM_SCENARIO,
                  on_step: Callable[[int, SwarmState, ControllerPair | None, np.ndarray | None, StepDetail], None] | None = None,
                  ) -> KinematicResult:
    """Step the model for the scenario's duration; ``record_path`` records the operator (JSONL).

    ``operator``: a controller source to fly instead of the scenario's (closed at the end, as the
    scenario's is; None: no operator). ``on_step(k, state, pair, u, detail)`` is called after
    each step with the state it reached, the pair and influence that made it (None without an
    operator) and what the step did to each agent (``StepDetail``: d_i, α·u_i as applied, the
    bound flags, the turn agreement): the console's kinematic backend paces and shows the
    flight from it (``scenarios/live_kinematic.py``), so the flight it shows is this runner's,
    step for step. An exception from it ends the run (the operator is closed; no metrics)."""
    params = scenario.couzin
    env = scenario.environment
    tuning = scenario.tuning
    rng = np.random.default_rng(scenario.seed)
    state = spawn_state(scenario, rng)
    steps = int(round(scenario.duration_s / params.tau_s))
    recorder = make_recorder(scenario, state.n, keep_trajectories=state.n <= MAX_TRAJECTORY_AGENTS)
    operator = make_operator(scenario, record_path) if operator is FROM_SCENARIO else operator
    try:
        u = np.zeros((state.n, 3))
        bound = np.zeros(state.n, dtype=bool)
        pair = ControllerPair.idle(0.0)
        u_mean = np.zeros(3)
        influencing = operator is not None and tuning.alpha != 0.0
        # A state is recorded once the step from it has run: that step's neighbour scan counts
        # the state's close pairs (the safety events) on the way, so the recorder need not
        # (0.9 ms of a 7 ms tick at N = 10 000). What the state's row says about the step that
        # produced it (influence, hands, autonomy, the law's per-agent detail) waits in
        # ``made_by``; the last state counts its own pairs.
        made_by: tuple = (u.mean(axis=0), (False, False), 1.0, None)
        for k in range(steps):
            if operator is not None:
                vel = state.vel_ned(params.speed_m_s)
                view = SwarmView(state.t_s, state.pos_ned[state.active], vel[state.active], env, tuning)
                pair = operator.sample(state.t_s, view)
                field = influence_terms(state.pos_ned, vel, pair, tuning, state.active)
                u, bound = field.u_ned, field.bound & state.active
                u_mean = u[state.active].mean(axis=0)
            result = swarm.step(state, params, env, rng, u_ned=u if operator is not None else None, alpha=tuning.alpha,
                                gate_repulsion=tuning.gate_repulsion, counterfactual=influencing)
            recorder.record(state.t_s, state.pos_ned, state.heading_ned, state.active, made_by[0], tuning.alpha,
                            made_by[1], autonomy_share=made_by[2], close_pairs=result.close_pairs_before,
                            detail=made_by[3])
            state = result.state
            engaged = (pair.left.active_weight > 0, pair.right.active_weight > 0)
            detail = StepDetail(result.desired_ned, result.alpha_u_ned, bound, result.zone_counts, result.turn_cos)
            made_by = (u_mean, engaged, swarm.autonomy_share(
                result.desired_ned, result.alpha_u_ned if operator is not None else None, state.active), detail)
            if progress is not None and (k & 63) == 0:
                progress(state.t_s)
            if on_step is not None:
                on_step(k, state, pair if operator is not None else None, u if operator is not None else None, detail)
        recorder.record(state.t_s, state.pos_ned, state.heading_ned, state.active, made_by[0], tuning.alpha,
                        made_by[1], autonomy_share=made_by[2], detail=made_by[3])
        effort = getattr(getattr(operator, "source", operator), "effort", None)
        effort_figures = effort() if callable(effort) else {}
    finally:
        if operator is not None:
            operator.close()
    metrics = recorder.summary(steps=steps, duration_s=steps * params.tau_s)
    metrics.update(effort_figures)
    return KinematicResult(metrics=metrics, recorder=recorder, final_state=state)
