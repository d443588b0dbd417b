"""``swarmgcs bench swarm``: the model's step benchmark (``gcs.bench.swarm``), then the path
users take at scale, side by side in CPU time.

At N = 10 000 with small zones (free space, spawn at ``DENSITY``, no operator):
``swarmgcs run``'s kinematic backend (model, metrics, recording) per step, the bare
``gcs.swarm.step`` over the *same* trajectory (same spawn and seed; checked), and the plain
scipy cKDTree reference step ``gcs.bench.swarm.step_ckdtree`` from the spawn. Targets (issue
14): run within 1.5x of bare, and at least 10x faster than the cKDTree step. It lives here,
not in ``gcs.bench``, because the runner is ``scenarios``' and ``gcs`` never imports it.
"""

from __future__ import annotations

import time

import numpy as np

from gcs.bench import swarm as swarm_bench
from gcs.swarm import step
from scenarios.config import scenario_from_mapping
from scenarios.kinematic import run_kinematic, spawn_state

__all__ = ["main", "runner_vs_bare"]


def runner_vs_bare(n: int = 10_000, steps: int = 60, kdtree_steps: int = 10) -> dict[str, float]:
    """CPU ms per step: ``swarmgcs run``'s kinematic backend on a free-space scenario (small
    zones, spawn at DENSITY), the bare ``gcs.swarm.step`` over the same trajectory (same
    spawn and seed, no operator: the same states), and ``step_ckdtree`` (NaN without scipy).

    The reference is timed on ``kdtree_steps`` states spread evenly over that same trajectory
    (``kdtree_ms``, the mean, as ``run_ms`` and ``bare_ms`` are means over the trajectory): the
    swarm contracts and splits as it flies, and a step's cost follows its density, so a
    reference timed on other states compares unlike work. ``kdtree_spawn_ms`` is the mean of
    ``kdtree_steps`` consecutive reference steps from the spawn, the measurement used before."""
    small = swarm_bench.ZONES["small"]
    values = {"run": {"duration_s": steps * small.tau_s, "seed": 1, "record_trajectories": False},
              "vehicles": {"count": n}, "swarm": {"r_r": small.r_r, "dr_o": small.dr_o, "dr_a": small.dr_a},
              "spawn": {"density": swarm_bench.DENSITY}}
    scenario = scenario_from_mapping(values)
    run_kinematic(scenario_from_mapping({**values, "run": {**values["run"], "duration_s": 3 * small.tau_s}}))
    c0 = time.process_time()
    result = run_kinematic(scenario)
    run_ms = 1e3 * (time.process_time() - c0) / steps
    rng = np.random.default_rng(scenario.seed)
    state = spawn_state(scenario, rng)
    every = max(1, steps // max(1, kdtree_steps))
    visited = []  # (pos, heading) copies of the states the reference is timed on
    bare_s = 0.0
    for i in range(steps):
        if i % every == 0 and len(visited) < kdtree_steps:
            visited.append((np.array(state.pos_ned), np.array(state.heading_ned)))
        c0 = time.process_time()
        state = step(state, scenario.couzin, scenario.environment, rng).state
        bare_s += time.process_time() - c0
    out = {"run_ms": run_ms, "bare_ms": 1e3 * bare_s / steps,
           "same_trajectory": bool(np.array_equal(state.pos_ned, result.final_state.pos_ned)),
           "every_k": result.metrics["neighbour_metrics_every_k"], "kdtree_ms": float("nan"),
           "kdtree_spawn_ms": float("nan"), "kdtree_states": len(visited)}
    try:
        import scipy  # noqa: F401
    except ImportError:
        return out
    rng = np.random.default_rng(2)
    start = spawn_state(scenario, np.random.default_rng(scenario.seed))
    pos, head = np.array(start.pos_ned), np.array(start.heading_ned)
    swarm_bench.step_ckdtree(pos, head, scenario.couzin, rng)  # warm-up (imports, first allocation)
    c0 = time.process_time()
    for _ in range(kdtree_steps):
        pos, head = swarm_bench.step_ckdtree(pos, head, scenario.couzin, rng)
    out["kdtree_spawn_ms"] = 1e3 * (time.process_time() - c0) / kdtree_steps
    c0 = time.process_time()
    for pos, head in visited:
        swarm_bench.step_ckdtree(pos, head, scenario.couzin, rng)
    out["kdtree_ms"] = 1e3 * (time.process_time() - c0) / len(visited)
    return out


def main(quick: bool = False) -> int:
    status = swarm_bench.main(quick=quick)
    steps = 100 if quick else 300  # a 10 s (30 s) run: spawn and summary amortised as in real use
    kdtree_steps = 3 if quick else 10
    r = runner_vs_bare(steps=steps, kdtree_steps=kdtree_steps)
    print(f"N=10000 small zones, CPU ms/step over {steps} steps: swarmgcs run (kinematic) {r['run_ms']:.1f}, "
          f"bare step {r['bare_ms']:.1f} (same trajectory: {r['same_trajectory']}), "
          f"scipy cKDTree reference {r['kdtree_ms']:.1f} (on {r['kdtree_states']} states of the same trajectory; "
          f"{r['kdtree_spawn_ms']:.1f} over {kdtree_steps} steps from the spawn); run/bare "
          f"{r['run_ms'] / r['bare_ms']:.2f}x (target <= 1.5x), cKDTree/run {r['kdtree_ms'] / r['run_ms']:.2f}x "
          f"(target >= 10x; from the spawn {r['kdtree_spawn_ms'] / r['run_ms']:.2f}x); neighbour metrics every "
          f"{r['every_k']} steps")
    if not (r["run_ms"] <= 1.5 * r["bare_ms"] and r["kdtree_ms"] >= 10.0 * r["run_ms"]):
        print("targets missed: [(10000, 'run')]")
    return status
