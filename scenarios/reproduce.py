"""``swarmgcs reproduce --out DIR``: the paper's experiments, their figures and the claims page.

Experiments (``--only`` picks some; all by default on the kinematic backend):

- ``fig4``: ``pulse.toml`` at α = 5 and α = 0 — pulses against the centroid along the pulse axis;
- ``fig5``: ``canyon.toml`` (cohesive flight) at α = 0 and α = 5 over ``--seeds`` seeds;
- ``fig5b``: ``canyon_milling.toml`` (the milling swarm, as the paper flew Fig. 5b) at α = 5 and
  α = 0, and ``canyon_milling_on_track.toml`` (α = 0, gap on the track), over ``--seeds`` seeds;
- ``fig7``: ``milling.toml`` beside ``milling_guided.toml`` — Fig. 6's influence against the
  centroid, Fig. 7's average yaw (circular and arithmetic mean), and on the sitl backend the
  vehicles' roll and pitch from ATTITUDE;
- ``tradeoff`` (kinematic only): the sweeps ``scenarios/sweeps/alpha_tradeoff.toml`` (the
  canyon operator nudging) and ``alpha_tradeoff_held.toml`` (holding its planes throughout).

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
EXPERIMENTS = ("fig4", "fig5", "fig5b", "fig7", "tradeoff")
SWEEPS = {"tradeoff": SCENARIOS / "sweeps" / "alpha_tradeoff.toml",  # section of claims.json -> sweep file
          "tradeoff_held": SCENARIOS / "sweeps" / "alpha_tradeoff_held.toml"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("runs/reproduce"), help="where runs, figures and claims go")
    parser.add_argument("--backend", choices=("kinematic", "sitl"), default="kinematic")
    parser.add_argument("--seeds", type=int, help="seeds for the canyon runs (default: 10 kinematic, 1 sitl)")
    parser.add_argument("--only", help=f"comma-separated experiments to run, of {', '.join(EXPERIMENTS)} (default: all; "
                                       "sitl: all but tradeoff)")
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
    default = [e for e in EXPERIMENTS if args.backend == "kinematic" or e != "tradeoff"]
    only = default if not args.only else [e.strip() for e in args.only.split(",") if e.strip()]
    unknown = [e for e in only if e not in EXPERIMENTS]
    if unknown:
        print(f"swarmgcs reproduce: --only: unknown experiment {unknown[0]!r}; experiments: {', '.join(EXPERIMENTS)}", file=sys.stderr)
        return 2
    if args.backend != "kinematic" and "tradeoff" in only:
        print("swarmgcs reproduce: --only: the tradeoff sweep runs on the kinematic backend only", file=sys.stderr)
        return 2
    n_seeds = args.seeds or (10 if args.backend == "kinematic" else 1)
    seeds = list(range(1, n_seeds + 1))
    print(f"reproduce: backend {args.backend}, results in {out}/", flush=True)
    if not args.claims_only:
        started = time.process_time(), time.monotonic()
        runner = _Runner(args)
        steps = {"fig4": _fig4, "fig5": _fig5, "fig5b": _fig5b, "fig7": _fig7, "tradeoff": _tradeoff}
        for name in only:
            claims.update(steps[name](runner, out, seeds))
            claims["meta"] = _meta(args, seeds, claims.get("meta"), only)
            claims_path.write_text(json.dumps(claims, indent=1, default=float), encoding="utf-8")
        claims["meta"]["wall_time_s"] = round(time.monotonic() - started[1], 1)
        claims["meta"]["cpu_time_s"] = round(time.process_time() - started[0], 1)
        claims_path.write_text(json.dumps(claims, indent=1, default=float), encoding="utf-8")
    if "meta" not in claims:
        print(f"swarmgcs reproduce: {claims_path}: nothing measured yet", file=sys.stderr)
        return 2
    _figures(out)
    text = render(claims)
    (out / "claims.md").write_text(text, encoding="utf-8")
    print(text)
    if args.figures:
        _copy_figures(out, args.figures, claims)
    if args.docs:
        embed_in_doc(args.docs, claims)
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
    return {"backend": args.backend, "model": args.model, "speed_factor": _speed_factor(args) if args.backend != "kinematic" else None,
            "lockstep": bool(args.lockstep) if args.backend != "kinematic" else None,
            "seeds": seeds, "experiments": ran, "command": " ".join(parts),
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


def _fig5b(runner: _Runner, out: Path, seeds: list[int]) -> dict[str, Any]:
    from scenarios.config import load_scenario

    s = load_scenario(SCENARIOS / "canyon_milling.toml")
    guided = runner.seeds("canyon_milling", {}, seeds, out, "canyon_milling_alpha5")
    result: dict[str, Any] = {"fig5b": {"runs": guided, "u_max": s.tuning.u_max, "nudge_on_s": s.operator["nudge_on_s"],
                                        "nudge_off_s": s.operator["nudge_off_s"]}}
    if runner.backend == "kinematic":  # the controls: cheap here, minutes of flight over MAVLink
        result["fig5b_alpha0"] = {"runs": runner.seeds("canyon_milling", {"influence.alpha": 0.0}, seeds, out, "canyon_milling_alpha0")}
        on_track = load_scenario(SCENARIOS / "canyon_milling_on_track.toml")
        result["fig5b_on_track"] = {
            "runs": runner.seeds("canyon_milling_on_track", {}, seeds, out, "canyon_milling_on_track"),
            "wall_ahead_m": on_track.environment.walls[0].north_min_m - float(on_track.spawn_center_ned[0])}
    return result


def _fig7(runner: _Runner, out: Path, seeds: list[int]) -> dict[str, Any]:
    from scenarios.claims import run_summary
    from scenarios.config import load_scenario
    from scenarios.plots import load_run

    auto = runner.one("milling", out / "milling")
    guided = runner.one("milling_guided", out / "milling_guided")
    scenario = load_scenario(SCENARIOS / "milling_guided.toml")
    a_ts, g_ts = load_run(out / "milling")["ts"], load_run(out / "milling_guided")["ts"]
    op = scenario.operator
    settled = float(auto.get("settled_at_s") or 20.0)
    calm = a_ts["t"] >= settled
    yaw_a = a_ts["yaw_arith_mean_deg"][calm]
    windows = []
    axis_deg = {"north": 0.0, "east": 90.0, "south": 180.0, "west": -90.0}.get(op["axis"])
    widths = op["widths_s"] * len(op["times_s"]) if len(op["widths_s"]) == 1 else op["widths_s"]
    if axis_deg is not None:
        for start, width, amp in zip(op["times_s"], widths, op["amplitudes_m"]):
            heading = axis_deg if amp > 0 else ((axis_deg + 360.0) % 360.0) - 180.0
            def window_mean(ts: dict[str, np.ndarray]) -> float | None:
                w = (ts["t"] >= start + width / 2) & (ts["t"] < start + width)
                v = ts["yaw_arith_mean_deg"][w]
                v = v[np.isfinite(v)]
                return float(v.mean()) if v.size else None
            windows.append({"start_s": start, "heading_deg": heading, "guided_arith_deg": window_mean(g_ts),
                            "autonomous_arith_deg": window_mean(a_ts)})
    section: dict[str, Any] = {
        "yaw_autonomous": {"arith_mean_deg": float(np.nanmean(yaw_a)), "arith_sd_deg": float(np.nanstd(yaw_a)),
                           "resultant_mean": float(np.nanmean(a_ts["p_group"][calm]))},
        "yaw_pulses": windows, "settled_at_s": settled, "attitude": None}
    if np.isfinite(a_ts["roll_mean_deg"]).any() and np.isfinite(g_ts["roll_mean_deg"]).any():
        from gcs.loop.metrics import ks_statistic

        att: dict[str, Any] = {}
        g_calm = g_ts["t"] >= settled
        for ax in ("roll", "pitch"):
            va = a_ts[f"{ax}_mean_deg"][calm]
            vg = g_ts[f"{ax}_mean_deg"][g_calm]
            va, vg = va[np.isfinite(va)], vg[np.isfinite(vg)]
            att[f"{ax}_ks"] = ks_statistic(va, vg) if va.size and vg.size else None
            att[f"{ax}_mean_auto"], att[f"{ax}_sd_auto"] = float(va.mean()), float(va.std())
            att[f"{ax}_mean_guided"], att[f"{ax}_sd_guided"] = float(vg.mean()), float(vg.std())
        section["attitude"] = att
    return {"fig7": section,
            "milling": {"guided": run_summary(guided), "autonomous": run_summary(auto), "u_max": scenario.tuning.u_max}}


def _tradeoff(runner: _Runner, out: Path, seeds: list[int]) -> dict[str, Any]:
    from scenarios.sweep import load_sweep, run_sweep
    from scenarios.tradeoff import tradeoff_rows

    sections: dict[str, Any] = {}
    for section, path in SWEEPS.items():
        plan = load_sweep(path)
        records = run_sweep(plan, out / path.stem, workers=max(1, runner.args.workers),
                            log=lambda line: print(line, flush=True))
        rows = tradeoff_rows(records, plan.swept_keys)
        for row in rows:
            for k, v in row.items():
                if isinstance(v, float) and not math.isfinite(v):
                    row[k] = None
        fixed = {k: v for k, v in plan.points[0].items() if k not in plan.swept_keys} if plan.points else {}
        sections[section] = {"rows": rows, "sweep": str(path.relative_to(SCENARIOS.parent)), "fixed": fixed,
                             "scenario": plan.scenario.name, "figure": f"{path.stem}.png",
                             "failed": sum(r["status"] != "ok" for r in records)}
    return sections


# -- figures ----------------------------------------------------------------------------------
FIGURES = (  # (source in DIR, name in --figures)
    ("pulse/influence_centroid.png", "fig4_pulse_influence_centroid.png"),
    ("fig5/compare_trajectories3d.png", "fig5_canyon_trajectories.png"),
    ("fig5b/compare_trajectories3d.png", "fig5b_canyon_milling_trajectories.png"),
    ("canyon_milling_alpha5/order.png", "fig5b_canyon_milling_order.png"),
    ("milling_guided/influence_centroid.png", "fig6_influence_centroid.png"),
    ("fig7/compare_yaw.png", "fig7_yaw.png"),
    ("milling_guided/order.png", "milling_guided_order.png"),
    ("alpha_tradeoff/alpha_tradeoff.png", "alpha_tradeoff.png"),
    ("alpha_tradeoff_held/alpha_tradeoff_held.png", "alpha_tradeoff_held.png"),
)


def _figures(out: Path) -> None:
    from scenarios.plots import plot_compare

    for a, b, dst in (("canyon_alpha0", "canyon_alpha5", "fig5"), ("canyon_milling_alpha0", "canyon_milling_alpha5", "fig5b"),
                      ("milling", "milling_guided", "fig7")):
        if (out / a / "metrics.json").exists() and (out / b / "metrics.json").exists():
            plot_compare(out / a, out / b, out / dst)


def _copy_figures(out: Path, figures: Path, claims: dict[str, Any]) -> None:
    from scenarios.claims import block_name

    figures.mkdir(parents=True, exist_ok=True)
    name = block_name(claims["meta"])
    prefix = "" if name == "kinematic" else f"{name}_"
    for src, dst in FIGURES:
        if (out / src).exists():
            shutil.copyfile(out / src, figures / f"{prefix}{dst}")
    (figures / f"claims_{name}.json").write_text(json.dumps(claims, indent=1, default=float), encoding="utf-8")
    print(f"reproduce: figures and claims_{name}.json copied to {figures}/", file=sys.stderr)
