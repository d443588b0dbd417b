"""``swarmgcs reproduce --out DIR``: the paper's experiments, their figures and the claims page.

Experiments (``--only`` picks some; all by default on the kinematic backend):

- ``fig4``: ``pulse.toml`` at α = 5 and α = 0 — pulses against the centroid along the pulse axis;
- ``fig5``: ``canyon.toml`` (cohesive flight) at α = 0 and α = 5 over ``--seeds`` seeds;
- ``walls`` (kinematic only): ``walls.toml``'s trials, every geometry x law x alpha of
  ``scenarios.experiments`` over the seeds, 300 s each: agent-steps inside a solid;
- ``fig5b``: ``canyon_milling.toml`` (the milling swarm and the watching shepherd) in each arm
  of ``FIG5B_ARMS`` and its controls (the same operator at α = 0; a mill settled before the gap,
  ``canyon_milling_centred.toml``), each run against its α = 0 twin;
- ``alpha`` (kinematic only): the α curve, ``canyon_milling_canyon_op.toml`` (the holding canyon
  operator) over ``ALPHAS`` in each arm of ``ALPHA_ARMS``;
- ``fig7``: ``milling.toml`` and ``milling_guided.toml`` (figures), and the sustained push
  toward +90 and -90 deg over ``FIG7_PUSHES``, judged against the twins (the frontier); on the
  sitl backend the vehicles' ATTITUDE roll and pitch in ``milling_guided.toml`` as shipped.

Seeds: 1-10 report (``--quick``: 1-3); ``--tuning-seeds`` runs 101-110, where parameters are
chosen. Every section of claims.json is stamped with the commit, code hash, scenario files'
hash and package version it was computed at.

Each experiment writes its section of ``DIR/claims.json`` (sections of earlier runs in DIR are
kept), then ``DIR/claims.md`` is rendered from the whole file (``scenarios.claims``);
``--docs docs/reproduction.md`` writes the same block into the page between this backend's
markers and ``--figures DIR`` copies the figures and claims.json there.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from gcs.extras import require
from gcs.resources import data_path

SCENARIOS = data_path("scenarios")  # the shipped scenario files (package data)
EXPERIMENTS = ("fig4", "fig5", "walls", "fig5b", "alpha", "fig7", "stroke")
KINEMATIC_ONLY = ("walls", "alpha", "stroke")
DEFAULT_ONLY = ("fig4", "fig5", "walls", "fig5b", "alpha", "fig7")  # stroke: with --tuning-seeds, where defaults are chosen
REPORT_SEED, TUNING_SEED = 1, 101  # parameters are picked on 101-110 and reported on 1-10 (issue 18)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="where runs, figures and claims go")
    parser.add_argument("--backend", choices=("kinematic", "sitl"), default="kinematic")
    parser.add_argument("--seeds", type=int, help="seeds for the canyon runs (default: 10 kinematic, 1 sitl)")
    parser.add_argument("--quick", action="store_true", help="3 seeds per arm instead of 10 (every claim, kinematic: minutes)")
    parser.add_argument("--tuning-seeds", action="store_true",
                        help=f"seeds from {TUNING_SEED} (where parameters are chosen) instead of from {REPORT_SEED} (where they are reported)")
    parser.add_argument("--only", help=f"comma-separated experiments to run, of {', '.join(EXPERIMENTS)} (default: all; "
                                       "sitl: all but walls and alpha)")
    parser.add_argument("--workers", type=int, default=2, help="kinematic: worker processes for the multi-seed runs and the sweep")
    parser.add_argument("--speed-factor", type=float, default=None,
                        help="sitl backend: simulated time runs up to this many times faster than real time "
                             "(default 10 in lockstep, 1 without)")
    parser.add_argument("--lockstep", action=argparse.BooleanOptionalAction, default=True,
                        help="sitl backend: the GCS and the vehicles on one clock (exact rates, as fast as the "
                             "CPUs allow up to --speed-factor; default on)")
    parser.add_argument("--port-offset", type=int, default=0, help="sitl backend: add this to every port (beside other SITL runs)")
    parser.add_argument("--model", choices=("f450", "point"), help="sitl backend: the vehicle model (default: the scenarios')")
    parser.add_argument("--claims-only", action="store_true",
                        help="run nothing: render claims.md (and --docs, --figures) from DIR/claims.json")
    parser.add_argument("--figures", type=Path, help="also copy the figures (PNG) and claims.json here, e.g. docs/figures")
    parser.add_argument("--docs", type=Path, help="write the claims block into this page, e.g. docs/reproduction.md")


def _run(name: str, out: Path, backend: str, overrides: dict[str, Any], speed_factor: float,
         port_offset: int = 0, lockstep: bool = True) -> dict[str, Any]:
    from scenarios.run import execute

    options = None
    if backend == "sitl":
        from scenarios.sitl import SitlOptions

        options = SitlOptions(port_offset=port_offset, lockstep=lockstep)
    return execute(SCENARIOS / f"{name}.toml", backend=backend, out_dir=out, overrides=overrides,
                   speed_factor=speed_factor, quiet=True, sitl_options=options)


def _pulse_response(run_dir: Path, axis_col: int, times: list[float], widths: list[float], amps: list[float]) -> list[tuple[float, float]]:
    data = np.genfromtxt(run_dir / "timeseries.csv", delimiter=",", names=True)
    t = data["t"]
    centroid = data[("centroid_n", "centroid_e", "centroid_d")[axis_col]]
    out = []
    for start, width, amp in zip(times, widths * len(times) if len(widths) == 1 else widths, amps * len(times) if len(amps) == 1 else amps):
        i0, i1 = np.searchsorted(t, start), min(np.searchsorted(t, start + width), len(t) - 1)
        out.append((amp, float(centroid[i1] - centroid[i0])))
    return out


def run(args: argparse.Namespace) -> int:
    require("matplotlib")  # the figures are the point: say so before an hour of runs
    try:
        return _reproduce(args)
    except RuntimeError as exc:
        from scenarios.sitl import SitlBringUpError  # only the sitl backend raises it

        if not isinstance(exc, SitlBringUpError):
            raise
        print(f"swarmgcs reproduce: the fleet could not be brought up: {exc}", file=sys.stderr)
        return 1


def _speed_factor(args: argparse.Namespace) -> float:
    if args.backend != "sitl":
        return 1.0
    from scenarios.run import sitl_speed_factor

    return sitl_speed_factor(args.speed_factor, args.lockstep)


class _Runner:
    """Runs scenario files on the chosen backend: one run into a directory, or many seeds."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.backend = args.backend
        self.base: dict[str, Any] = {"vehicles.model": args.model} if args.model else {}
        self.speed_factor = _speed_factor(args)

    def one(self, name: str, out_dir: Path, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
        a = self.args
        print(f"reproduce: {name} {overrides or ''} -> {out_dir}", flush=True)
        return _run(name, out_dir, self.backend, {**self.base, **(overrides or {})}, self.speed_factor, a.port_offset,
                    a.lockstep)

    def seeds(self, name: str, overrides: dict[str, Any], seeds: list[int], out: Path, tag: str) -> list[dict[str, Any]]:
        """Metrics of ``name`` over ``seeds``: the first seed as a full run directory (figures),
        the others in worker processes (kinematic) or as run directories (sitl)."""
        from scenarios.claims import run_summary

        first = self.one(name, out / tag, {**overrides, "run.seed": seeds[0]})
        results = [run_summary(first, seeds[0])]
        rest = seeds[1:]
        if not rest:
            return results
        if self.backend == "kinematic":
            from scenarios.sweep import run_point

            with ProcessPoolExecutor(max_workers=max(1, self.args.workers)) as pool:
                futures = [pool.submit(run_point, str(SCENARIOS / f"{name}.toml"), {**overrides, "run.seed": s}) for s in rest]
                for seed, fut in zip(rest, futures):
                    outcome = fut.result()
                    if outcome["status"] != "ok":
                        raise RuntimeError(f"{name} seed {seed}: {outcome['error']}")
                    results.append(run_summary(outcome["metrics"], seed))
        else:
            for s in rest:
                results.append(run_summary(self.one(name, out / f"{tag}_s{s}", {**overrides, "run.seed": s}), s))
        return results


def _commit() -> str | None:
    """The checkout's git commit (and '+changes' if it has uncommitted ones), when there is one."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if head.returncode != 0:
        return None
    return head.stdout.strip() + ("+changes" if dirty.stdout.strip() else "")


def _stamp() -> dict[str, Any]:
    """What a claims block was computed at: the commit, the code's and the shipped scenario
    files' hash and the package version (scenarios.twin)."""
    import hashlib

    from scenarios.twin import code_hash, package_version

    h = hashlib.sha256()
    for path in sorted(SCENARIOS.rglob("*.toml")):
        h.update(path.relative_to(SCENARIOS).as_posix().encode())
        h.update(path.read_bytes())
    return {"commit": _commit(), "code_hash": code_hash(), "config_hash": h.hexdigest()[:16], "version": package_version()}


def _load_average() -> str:
    try:
        return ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "?"


def _reproduce(args: argparse.Namespace) -> int:
    from scenarios.claims import embed_in_doc, render

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    claims_path = out / "claims.json"
    claims: dict[str, Any] = json.loads(claims_path.read_text()) if claims_path.exists() else {}
    if claims.get("meta", {}).get("backend") not in (None, args.backend):
        print(f"swarmgcs reproduce: {out} holds a {claims['meta']['backend']} reproduction; use another --out", file=sys.stderr)
        return 2
    if "meta" in claims and bool(claims["meta"].get("tuning_seeds")) != bool(args.tuning_seeds):
        print(f"swarmgcs reproduce: {out} holds a reproduction on the {'tuning' if claims['meta'].get('tuning_seeds') else 'report'} "
              "seeds; use another --out", file=sys.stderr)
        return 2
    default = [e for e in DEFAULT_ONLY if args.backend == "kinematic" or e not in KINEMATIC_ONLY]
    only = default if not args.only else [e.strip() for e in args.only.split(",") if e.strip()]
    unknown = [e for e in only if e not in EXPERIMENTS]
    if unknown:
        print(f"swarmgcs reproduce: --only: unknown experiment {unknown[0]!r}; experiments: {', '.join(EXPERIMENTS)}", file=sys.stderr)
        return 2
    if args.backend != "kinematic" and set(only) & set(KINEMATIC_ONLY):
        print(f"swarmgcs reproduce: --only: {', '.join(KINEMATIC_ONLY)} run on the kinematic backend only", file=sys.stderr)
        return 2
    n_seeds = args.seeds or (3 if args.quick else 10 if args.backend == "kinematic" else 1)
    first = TUNING_SEED if args.tuning_seeds else REPORT_SEED
    seeds = list(range(first, first + n_seeds))
    print(f"reproduce: backend {args.backend}, results in {out}/", flush=True)
    if not args.claims_only:
        started = time.process_time(), time.monotonic()
        runner = _Runner(args)
        steps = {"fig4": _fig4, "fig5": _fig5, "walls": _walls, "fig5b": _fig5b, "alpha": _alpha, "fig7": _fig7,
                 "stroke": _stroke}
        stamp = _stamp()
        for name in only:
            t0 = time.monotonic()
            sections = steps[name](runner, out, seeds)
            for section in sections.values():
                section["stamp"] = {**stamp, "seeds": seeds, "wall_time_s": round(time.monotonic() - t0, 1)}
            claims.update(sections)
            claims["meta"] = _meta(args, seeds, claims.get("meta"), only)
            claims_path.write_text(json.dumps(claims, indent=1, default=float), encoding="utf-8")
        claims["meta"]["wall_time_s"] = round(time.monotonic() - started[1], 1)
        claims["meta"]["cpu_time_s"] = round(time.process_time() - started[0], 1)
        claims_path.write_text(json.dumps(claims, indent=1, default=float), encoding="utf-8")
    if "meta" not in claims:
        print(f"swarmgcs reproduce: {claims_path}: nothing measured yet", file=sys.stderr)
        return 2
    _figures(out, claims)
    text = render(claims)
    (out / "claims.md").write_text(text, encoding="utf-8")
    print(text)
    if args.figures:
        _copy_figures(out, args.figures, claims)
    if args.docs:  # the page renders what the figures directory keeps: the slim copy
        from scenarios.claims import slim

        embed_in_doc(args.docs, slim(claims))
        print(f"reproduce: claims written into {args.docs}", file=sys.stderr)
    return 0


def _meta(args: argparse.Namespace, seeds: list[int], old: dict[str, Any] | None, only: list[str]) -> dict[str, Any]:
    ran = sorted(set((old or {}).get("experiments", [])) | set(only), key=EXPERIMENTS.index)
    parts = ["swarmgcs reproduce"] + ([f"--backend {args.backend}"] if args.backend != "kinematic" else [])
    if args.model:
        parts.append(f"--model {args.model}")
    if args.backend != "kinematic":
        parts.append(f"--speed-factor {_speed_factor(args):g}" + ("" if args.lockstep else " --no-lockstep"))
    if args.seeds:
        parts.append(f"--seeds {args.seeds}")
    if args.quick:
        parts.append("--quick")
    if args.tuning_seeds:
        parts.append("--tuning-seeds")
    return {"backend": args.backend, "model": args.model, "speed_factor": _speed_factor(args) if args.backend != "kinematic" else None,
            "lockstep": bool(args.lockstep) if args.backend != "kinematic" else None,
            "seeds": seeds, "tuning_seeds": bool(args.tuning_seeds), "experiments": ran, "command": " ".join(parts),
            "generated_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "load_average": _load_average(),
            "commit": _commit()}


# -- experiments: each returns its sections of claims.json -----------------------------------
def _fig4(runner: _Runner, out: Path, seeds: list[int]) -> dict[str, Any]:
    from scenarios.claims import run_summary
    from scenarios.config import load_scenario

    guided = runner.one("pulse", out / "pulse")
    runner.one("pulse", out / "pulse_alpha0", {"influence.alpha": 0.0})
    scenario = load_scenario(SCENARIOS / "pulse.toml")
    op = scenario.operator
    col = {"north": 0, "south": 0, "east": 1, "west": 1, "down": 2, "up": 2}[op["axis"]]
    sign = -1.0 if op["axis"] in ("south", "west", "up") else 1.0
    resp = [(a, sign * d) for a, d in _pulse_response(out / "pulse", col, op["times_s"], op["widths_s"], op["amplitudes_m"])]
    resp0 = [(a, sign * d) for a, d in _pulse_response(out / "pulse_alpha0", col, op["times_s"], op["widths_s"], op["amplitudes_m"])]
    return {"fig4": {"pulses": resp, "pulses_alpha0": resp0, "guided": run_summary(guided),
                     "u_max": scenario.tuning.u_max, "follow": op["follow"]}}


def _fig5(runner: _Runner, out: Path, seeds: list[int]) -> dict[str, Any]:
    from scenarios.config import load_scenario

    auto = runner.seeds("canyon", {"influence.alpha": 0.0}, seeds, out, "canyon_alpha0")
    guided = runner.seeds("canyon", {}, seeds, out, "canyon_alpha5")
    return {"fig5a": {"runs": auto}, "fig5_parallel": {"runs": guided, "u_max": load_scenario(SCENARIOS / "canyon.toml").tuning.u_max}}


def _points(runner: _Runner, fn: Any, points: list[tuple[str, dict[str, Any]]], what: str) -> list[dict[str, Any]]:
    from scenarios.experiments import run_points

    print(f"reproduce: {what}: {len(points)} kinematic runs", flush=True)
    return run_points(fn, points, max(1, runner.args.workers))


def _with_seeds(results: list[dict[str, Any]], seeds: list[int]) -> list[dict[str, Any]]:
    return [{**r, "seed": s} for r, s in zip(results, seeds)]


def _influence_keys(values: dict[str, Any]) -> dict[str, Any]:
    return {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in values.items() if k.startswith(("influence.", "swarm."))}


def _walls(runner: _Runner, out: Path, seeds: list[int]) -> dict[str, Any]:
    """The wall trials (item 3): every geometry x law x alpha over the seeds, 300 s each."""
    from scenarios.experiments import WALL_ALPHAS, WALL_GEOMETRIES, WALL_LAWS, plain_point

    cells = [(g, law, a) for g in WALL_GEOMETRIES for law in WALL_LAWS for a in WALL_ALPHAS]
    points = [("walls", {**WALL_GEOMETRIES[g], **WALL_LAWS[law], "influence.alpha": a, "run.seed": s})
              for g, law, a in cells for s in seeds]
    results = _points(runner, plain_point, points, "walls")
    rows = []
    for k, (g, law, a) in enumerate(cells):
        runs = results[k * len(seeds):(k + 1) * len(seeds)]
        rows.append({"geometry": g, "law": law, "alpha": a, "runs": len(runs),
                     "contact_agent_steps": [int(r.get("wall_contact_agent_steps") or 0) for r in runs],
                     "min_separation_m": min((r.get("min_separation_m") or math.inf) for r in runs),
                     "duration_s": runs[0].get("duration_s") if runs else None})
    return {"walls": {"rows": rows, "seeds": seeds}}


def _fig5b(runner: _Runner, out: Path, seeds: list[int]) -> dict[str, Any]:
    from scenarios.config import load_scenario
    from scenarios.experiments import FIG5B_ARMS, FIG5B_CONTROLS, canyon_point

    s = load_scenario(SCENARIOS / "canyon_milling.toml")
    if runner.backend != "kinematic":  # over MAVLink: the shipped arm only, each seed a run directory with its twin
        from scenarios.experiments import summarise

        guided = [{**summarise(runner.one("canyon_milling", out / f"canyon_milling_s{x}", {"run.seed": x})), "seed": x}
                  for x in seeds]
        return {"fig5b": {"arms": {"shipped": guided}, "controls": {}, "tuning": _influence_keys(s.values)}}
    runner.one("canyon_milling", out / "canyon_milling_alpha5", {"run.seed": seeds[0]})  # the figures
    runner.one("canyon_milling", out / "canyon_milling_alpha0", {"run.seed": seeds[0], "influence.alpha": 0.0})
    arms = {}
    for arm, over in FIG5B_ARMS.items():
        arms[arm] = _with_seeds(_points(runner, canyon_point, [("canyon_milling", {**over, "run.seed": x}) for x in seeds],
                                        f"fig5b {arm}"), seeds)
    controls = {}
    for name, (scenario, over) in FIG5B_CONTROLS.items():
        controls[name] = _with_seeds(_points(runner, canyon_point, [(scenario, {**over, "run.seed": x}) for x in seeds],
                                             f"fig5b control {name}"), seeds)
    return {"fig5b": {"arms": arms, "controls": controls, "tuning": _influence_keys(s.values),
                      "operator": {k: v for k, v in s.operator.items() if isinstance(v, (int, float, str, bool))}}}


def _stroke(runner: _Runner, out: Path, seeds: list[int]) -> dict[str, Any]:
    """How the default stroke was chosen: canyon_milling over STROKES (run on the tuning seeds)."""
    from scenarios.config import load_scenario
    from scenarios.experiments import STROKES, canyon_point

    rows = []
    for length, speed in STROKES:
        over = {"influence.stroke_m": length, "influence.stroke_speed_m_s": speed}
        runs = _points(runner, canyon_point, [("canyon_milling", {**over, "run.seed": x}) for x in seeds], f"stroke {length:g} m")
        rows.append({"stroke_m": length, "stroke_speed_m_s": speed, "runs": _with_seeds(runs, seeds)})
    t = load_scenario(SCENARIOS / "canyon_milling.toml").tuning
    return {"stroke_choice": {"rows": rows, "shipped": [t.stroke_m or 0.0, t.stroke_speed_m_s or 0.0]}}


def _alpha(runner: _Runner, out: Path, seeds: list[int]) -> dict[str, Any]:
    """The alpha curve (item 6): the holding canyon operator, alpha over ALPHAS, each arm."""
    from scenarios.experiments import ALPHA_ARMS, ALPHAS, canyon_point

    rows = []
    for arm, over in ALPHA_ARMS.items():
        points = [("canyon_milling_canyon_op", {**over, "influence.alpha": a, "run.seed": x}) for a in ALPHAS for x in seeds]
        results = _points(runner, canyon_point, points, f"alpha curve {arm}")
        for k, a in enumerate(ALPHAS):
            rows.append({"arm": arm, "alpha": a, "runs": _with_seeds(results[k * len(seeds):(k + 1) * len(seeds)], seeds)})
    return {"alpha_curve": {"rows": rows, "scenario": "canyon_milling_canyon_op.toml"}}


def _fig7(runner: _Runner, out: Path, seeds: list[int]) -> dict[str, Any]:
    from scenarios.experiments import FIG7_PUSHES, FIG7_SIGNS, fig7_overrides, fig7_point

    if runner.backend != "kinematic":
        return {"fig7": {"sitl": _fig7_sitl(runner, out, seeds)}}
    runner.one("milling", out / "milling")
    runner.one("milling_guided", out / "milling_guided")
    rows = []
    for sign in FIG7_SIGNS:
        points = [("milling_guided", {**fig7_overrides(p, sign), "run.seed": x}) for p in FIG7_PUSHES for x in seeds]
        results = _points(runner, fig7_point, points, f"fig7 toward {sign}")
        for k, p in enumerate(FIG7_PUSHES):
            rows.append({"sign": sign, "push": p, "runs": _with_seeds(results[k * len(seeds):(k + 1) * len(seeds)], seeds)})
    return {"fig7": {"rows": rows}}


def _fig7_sitl(runner: _Runner, out: Path, seeds: list[int]) -> list[dict[str, Any]]:
    """Over MAVLink: milling_guided as shipped on each seed, its roll and pitch (ATTITUDE) over
    the influenced ticks against the alpha = 0 twin flown the same way (scenarios.run's twin)."""
    keep = ("roll_ks_during", "pitch_ks_during", "roll_mean_delta_deg", "pitch_mean_delta_deg", "yaw_circular_mean_deg",
            "yaw_resultant", "yaw_arithmetic_mean_deg", "bank_ks_during", "vehicles_lost", "m_group_during")
    runs = []
    for x in seeds:
        metrics = runner.one("milling_guided", out / f"milling_guided_s{x}", {"run.seed": x})
        runs.append({"seed": x, **{k: metrics.get(k) for k in keep}})
    return runs


# -- figures ----------------------------------------------------------------------------------
FIGURES = (  # (source in DIR, name in --figures)
    ("pulse/influence_centroid.png", "fig4_pulse_influence_centroid.png"),
    ("fig5/compare_trajectories3d.png", "fig5_canyon_trajectories.png"),
    ("fig5b/compare_trajectories3d.png", "fig5b_canyon_milling_trajectories.png"),
    ("canyon_milling_alpha5/order.png", "fig5b_canyon_milling_order.png"),
    ("milling_guided/influence_centroid.png", "fig6_influence_centroid.png"),
    ("fig7/compare_yaw.png", "fig7_yaw.png"),
    ("fig7_frontier.png", "fig7_frontier.png"),
    ("alpha_curve.png", "alpha_curve.png"),
)


def _figures(out: Path, claims: dict[str, Any]) -> None:
    from scenarios.plots import plot_compare

    for a, b, dst in (("canyon_alpha0", "canyon_alpha5", "fig5"), ("canyon_milling_alpha0", "canyon_milling_alpha5", "fig5b"),
                      ("milling", "milling_guided", "fig7")):
        if (out / a / "metrics.json").exists() and (out / b / "metrics.json").exists():
            plot_compare(out / a, out / b, out / dst)
    if "alpha_curve" in claims or ("fig7" in claims and claims["fig7"].get("rows")):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    if "alpha_curve" in claims:
        from scenarios.claims import alpha_rows

        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        for arm, rows in alpha_rows(claims["alpha_curve"]).items():
            ax[0].plot([r["alpha"] for r in rows], [r["goal_speed_m_s"] for r in rows], "o-", label=arm)
            ax[1].plot([r["turn_agreement"] for r in rows], [r["goal_speed_m_s"] for r in rows], "o-", label=arm)
        ax[0].set_xlabel("α (the setting)")
        ax[1].set_xlabel("turn_agreement (emergent: 1 = the operator changed nothing)")
        for a_ in ax:
            a_.set_ylabel("goal-directed centroid speed (m/s)")
            a_.legend()
        fig.tight_layout()
        fig.savefig(out / "alpha_curve.png", dpi=110)
        plt.close(fig)
    if "fig7" in claims and claims["fig7"].get("rows"):
        from scenarios.claims import _median

        fig, ax = plt.subplots(figsize=(6, 4))
        for sign in ("east", "west"):
            rows = [r for r in claims["fig7"]["rows"] if r["sign"] == sign]
            ax.plot([_median([x.get("yaw_resultant") for x in r["runs"]]) for r in rows],
                    [_median([x.get("bank_ks_during") for x in r["runs"]]) for r in rows], "o-", label=f"toward {sign}")
            for r in rows:
                ax.annotate(f"{r['push']:g}", (_median([x.get("yaw_resultant") for x in r["runs"]]),
                                               _median([x.get("bank_ks_during") for x in r["runs"]])))
        ax.axhline(0.2, ls=":", c="k")
        ax.axvline(0.25, ls=":", c="k")
        ax.set_xlabel("yaw resultant in the push window (departure)")
        ax.set_ylabel("bank KS against the twin (0: roll alike)")
        ax.set_title("Fig. 7's frontier: labels are |α·u|")
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "fig7_frontier.png", dpi=110)
        plt.close(fig)


def _copy_figures(out: Path, figures: Path, claims: dict[str, Any]) -> None:
    from scenarios.claims import block_name, slim

    figures.mkdir(parents=True, exist_ok=True)
    name = block_name(claims["meta"])
    prefix = "" if name == "kinematic" else f"{name}_"
    for src, dst in FIGURES:
        if (out / src).exists():
            shutil.copyfile(out / src, figures / f"{prefix}{dst}")
    (figures / f"claims_{name}.json").write_text(json.dumps(slim(claims), separators=(",", ":"), default=float), encoding="utf-8")
    print(f"reproduce: figures and claims_{name}.json copied to {figures}/", file=sys.stderr)
