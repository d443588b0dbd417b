"""The runs behind issue 18's claims: one point is one kinematic run of a shipped scenario with
overrides, judged against the α = 0 twin of the same seed (``scenarios.twin``), reduced to the
flat figures ``scenarios.claims`` judges. Each function is a top-level callable so that worker
processes can run points side by side (``run_points``); every point's figures come from the
run, none from the scenario's settings.

- ``canyon_point``: metrics.json's figures plus the retention against the twin and which of the
  retention criteria the run meets (Fig. 5b, the α curve, the wall trials);
- ``fig7_point``: a sustained push on the mill, the yaw and bank statistics over the push's
  window (its first ``FIG7_SETTLE_S`` left out) against the twin's same ticks, and the twin's
  own yaw over its settled run (the autonomous mill of Fig. 7).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from gcs.resources import data_path

__all__ = ["FIG7_SETTLE_S", "canyon_point", "fig7_point", "plain_point", "run_points", "scenario_path", "summarise"]

# the first seconds of a Fig. 7 push are the turn into it, not the state it holds
FIG7_SETTLE_S = 5.0


def scenario_path(name: str) -> Path:
    """A shipped scenario by name (``canyon_milling``) or a path to any scenario file."""
    return Path(name) if name.endswith(".toml") else data_path("scenarios", f"{name}.toml")


def _scalars(d: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, float) and not math.isfinite(v):
            out[k] = None
        elif isinstance(v, (bool, int, float, str)) or v is None:
            out[k] = v
    return out


def canyon_point(scenario: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """One run and its retention against the twin: metrics' scalar figures, the retention
    figures, ``retention_met`` (each criterion: True, False or None) and ``retention_all``."""
    from scenarios.twin import kinematic_with_twin

    result, _, ret = kinematic_with_twin(scenario_path(scenario), dict(overrides))
    return summarise({**result.metrics, **(ret or {})}, has_twin=ret is not None)


def summarise(metrics: Mapping[str, Any], has_twin: bool = True) -> dict[str, Any]:
    """A run's metrics (with the retention figures merged in, as ``swarmgcs run`` writes
    them) reduced to what the claims judge: the scalars, the centroid's start and end, and
    ``retention_met`` / ``retention_all`` when the run had a twin."""
    from gcs.loop.retention import retention_verdict

    out = _scalars(metrics)
    out["centroid_start_ned"] = metrics.get("centroid_start_ned")
    out["centroid_end_ned"] = metrics.get("centroid_end_ned")
    if has_twin and metrics.get("nn_ks_null_q95", "absent") != "absent":
        met = [None if ok is None else bool(ok) for _, _, ok in retention_verdict(dict(metrics))]
        out["retention_met"] = met
        out["retention_all"] = None if any(ok is None for ok in met) else all(met)
    return out


def fig7_point(scenario: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A pulse operator's sustained push (its first pulse) on the mill: over the push's window
    after FIG7_SETTLE_S, the yaw's circular mean, resultant and arithmetic mean, the bank KS
    and, with ATTITUDE, roll and pitch against the twin's same ticks; the twin's yaw over its
    settled run; m_group in the window for both."""
    from gcs.loop.retention import circular_stats, retention
    from scenarios.config import load_scenario
    from scenarios.twin import ensure_twin, kinematic_with_twin, write_kinematic_twin

    path = scenario_path(scenario)
    sc = load_scenario(path, dict(overrides))
    op = sc.operator
    start, width = float(op["times_s"][0]), float(op["widths_s"][0])
    _, arrays, _ = kinematic_with_twin(path, dict(overrides))
    twin, _, _ = ensure_twin(path, dict(overrides), "kinematic", write_kinematic_twin)
    t = arrays.t_s
    window = (t >= start + FIG7_SETTLE_S) & (t < start + width)
    ret = retention(arrays, twin, window)
    keep = ("yaw_circular_mean_deg", "yaw_resultant", "yaw_arithmetic_mean_deg", "yaw_resultant_twin",
            "yaw_arithmetic_mean_deg_twin", "bank_ks_during", "bank_abs_mean_deg", "bank_abs_mean_deg_twin",
            "nn_median_ratio", "nn_ks_during", "nn_ks_null_q95", "roll_ks_during", "pitch_ks_during",
            "roll_mean_delta_deg", "pitch_mean_delta_deg", "retention_window_s")
    out = {k: ret.get(k) for k in keep}
    out["m_group_window"] = float(np.nanmean(arrays.m_group[window])) if window.any() else None
    out["m_group_window_twin"] = float(np.nanmean(twin.m_group[window])) if window.any() else None
    calm = twin.t_s >= twin.t_s[min(twin.settled, len(twin.t_s) - 1)]
    auto = circular_stats(twin.yaw_deg, calm)
    out.update({f"auto_{k}": v for k, v in auto.items()})
    return _scalars(out)


def _call(job: tuple[Callable[[str, Mapping[str, Any]], dict[str, Any]], str, dict[str, Any]]) -> dict[str, Any]:
    fn, scenario, overrides = job
    return fn(scenario, overrides)


def run_points(fn: Callable[[str, Mapping[str, Any]], dict[str, Any]], points: Sequence[tuple[str, dict[str, Any]]],
               workers: int, log: Callable[[str], None] | None = None) -> list[dict[str, Any]]:
    """``fn(scenario, overrides)`` for each point, in order, in ``workers`` processes (1: in
    this one). A point that raises stops the batch with the point named."""
    jobs = [(fn, s, dict(o)) for s, o in points]
    results: list[dict[str, Any]] = []
    if workers <= 1:
        iterator = map(_call, jobs)
        pool = None
    else:
        pool = ProcessPoolExecutor(max_workers=workers)
        iterator = pool.map(_call, jobs)
    try:
        for (scenario, overrides), res in zip(points, _checked(iterator, points)):
            if log:
                log(f"  {scenario} {overrides}: done")
            results.append(res)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    return results


def _checked(iterator, points):
    it = iter(iterator)
    for scenario, overrides in points:
        try:
            yield next(it)
        except StopIteration:
            return
        except Exception as exc:  # noqa: BLE001 - re-raised with the point that failed
            raise RuntimeError(f"{scenario} {overrides}: {type(exc).__name__}: {exc}") from exc


def plain_point(scenario: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """One run without a twin: metrics.json's scalar figures (the wall trials)."""
    from scenarios.config import load_scenario
    from scenarios.kinematic import run_kinematic

    result = run_kinematic(load_scenario(scenario_path(scenario), dict(overrides)))
    out = _scalars(result.metrics)
    out["centroid_end_ned"] = result.metrics.get("centroid_end_ned")
    return out


# -- the experiments' arms (docs/reproduction.md) ----------------------------------------------
# every arm leaves the law as the paper prints it except for the one thing it names
LINEAR = {"influence.stroke_m": 0.0, "influence.stroke_speed_m_s": 0.0, "influence.u_max": 0.0}
PAPER_LITERAL = {**LINEAR, "swarm.normalise_desired": False}  # eqs. 1-4's raw sums, eq. 9 unbounded
WALL_GEOMETRIES: dict[str, dict[str, Any]] = {
    "straight": {},  # walls.toml: the plane 35 m beyond the solid part, straight ahead
    # pulled north-east along the face into the gap's west corner (east 60 m)
    "slanted": {"operator.normal_ned": [0.7071, 0.7071, 0.0], "operator.pos_ned": [60.0, 60.0, -25.0]},
    # a gap 1.2x the mill's diameter (2 x 4.3 m) straight ahead
    "gap": {"environment.walls": [{"north_m": 25.0, "thickness_m": 2.0, "gap_east_min_m": -5.2, "gap_east_max_m": 5.2}]},
}
WALL_LAWS: dict[str, dict[str, Any]] = {
    "linear": LINEAR,
    "stroke": {**LINEAR, "influence.stroke_m": 1.0, "influence.stroke_speed_m_s": 1.0},
    "cap": {**LINEAR, "influence.u_max": 0.3},
}
WALL_ALPHAS = (20.0,)  # the hardest pull the issue names; alpha = 5 pulls less
FIG5B_ARMS: dict[str, dict[str, Any]] = {
    "shipped": {},  # canyon_milling.toml as shipped
    "paper_literal": PAPER_LITERAL,
    "B0": {"influence.B": [0.0, 0.0, 0.0]},
    "centroid_damping": {"influence.damping_on": "centroid"},
    "gate_repulsion": {"influence.gate_repulsion": True},
}
FIG5B_CONTROLS: dict[str, tuple[str, dict[str, Any]]] = {
    "alpha0": ("canyon_milling", {"influence.alpha": 0.0}),  # the same operator, alpha = 0
    "centred": ("canyon_milling_centred", {}),  # an alpha = 0 mill settled 10 m before the gap
}
# the spring's stroke l and the damper's v_s tried for the default (on the tuning seeds):
# (0, 0) is the law as printed; v_s follows l up to the swarm's speed
STROKES = ((0.0, 0.0), (0.1, 0.1), (0.5, 0.5), (1.0, 1.0), (3.0, 3.0), (5.0, 3.0), (10.0, 3.0))
ALPHAS = (0.0, 0.5, 1.0, 2.0, 5.0, 10.0)
ALPHA_ARMS: dict[str, dict[str, Any]] = {
    "shipped": {},  # canyon_milling_canyon_op.toml's law (canyon_milling's)
    "paper_literal": PAPER_LITERAL,
    "B0": {"influence.B": [0.0, 0.0, 0.0]},
}
# Fig. 7: the push |alpha u| every agent beyond the stroke gets (alpha K l, K = 1), set
# through the stroke at the scenario's alpha = 5
FIG7_PUSHES = (0.05, 0.1, 0.25, 0.5, 1.0, 2.5)
FIG7_ALPHA = 5.0
FIG7_SIGNS = {"east": 10.0, "west": -10.0}  # operator.amplitudes_m: toward +90 / -90 deg


def fig7_overrides(push: float, sign: str) -> dict[str, Any]:
    length = push / FIG7_ALPHA
    return {"influence.alpha": FIG7_ALPHA, "influence.stroke_m": length, "influence.stroke_speed_m_s": length,
            "operator.amplitudes_m": [FIG7_SIGNS[sign]]}
