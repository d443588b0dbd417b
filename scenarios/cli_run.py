"""``swarmgcs run SCENARIO.toml --backend kinematic|sitl --out DIR``."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path
from typing import Any

from gcs.extras import missing_extra
from gcs.logs import run_log
from scenarios.config import SCHEMA, ScenarioError, load_scenario, parse_overrides

__all__ = ["add_arguments", "run", "execute"]

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", help="scenario TOML file, or a shipped scenario's name (canyon, milling, ...; docs/scenarios.md)")
    parser.add_argument("--backend", choices=("kinematic", "sitl"), default="kinematic",
                        help="kinematic: the model alone (fast); sitl: simulated vehicles over MAVLink")
    parser.add_argument("--out", type=Path, help="run directory to write (default runs/<scenario>-<backend>)")
    parser.add_argument("--seed", type=int, help="override run.seed")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scenario key with a TOML value, e.g. --set swarm.dr_o=2 (repeatable)")
    parser.add_argument("--speed-factor", type=float, default=1.0, help="sitl: simulated time runs this many times faster")
    parser.add_argument("--record", type=Path, metavar="FILE",
                        help="record the operator's controller samples to FILE (JSONL; replay with operator.kind=replay)")
    parser.add_argument("--no-plots", action="store_true", help="skip the plots")
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.add_argument("--list-keys", action="store_true", help="print every scenario key with its default and exit")


def _print_keys() -> None:
    for key, spec in SCHEMA.items():
        extra = f" one of {', '.join(spec.choices)}" if spec.choices else (f" {spec.expect}" if spec.expect else "")
        print(f"{key:34s} = {spec.default!r:24s} {spec.help}{extra}")


def execute(scenario_path: str | Path, *, backend: str, out_dir: Path, overrides: dict[str, Any],
            speed_factor: float = 1.0, plots: bool = True, quiet: bool = False,
            record_path: Path | None = None, sitl_options: Any = None) -> dict[str, Any]:
    """Run one scenario and write its directory; returns the metrics. Raises ScenarioError on bad input."""
    from scenarios.output import staged_run_dir, write_json, write_timeseries, write_trajectories
    from gcs.loop.metrics import TIMESERIES_COLUMNS
    from scenarios.progress import Progress

    scenario = load_scenario(scenario_path, overrides)
    progress = Progress(f"{scenario.name} ({backend})", scenario.duration_s, enabled=not quiet)
    wall_start = time.monotonic()
    with staged_run_dir(out_dir) as stage, run_log(stage):  # DIR/swarmgcs.log, beside tlogs/
        log.info("run %s: backend %s, %d agents, %.1f s simulated, out %s", scenario.name, backend,
                 scenario.n_agents, scenario.duration_s, out_dir)
        if backend == "kinematic":
            from scenarios.kinematic import run_kinematic

            result = run_kinematic(scenario, progress=progress.update, record_path=record_path)
        else:
            from gcs.loop.sitl_backend import run_sitl

            # writes DIR/tlogs/ itself; its metrics add vehicles_lost, offboard_dropouts, ...
            kw = {} if sitl_options is None else {"options": sitl_options}  # gcs.loop.sitl_backend.SitlOptions
            result = run_sitl(scenario, stage, speed_factor=speed_factor, progress=progress.update, **kw)
        recorder = result.recorder
        progress.update(scenario.duration_s)
        progress.close()
        metrics = {
            "scenario": scenario.name,
            "scenario_file": str(scenario_path),
            "backend": backend,
            "seed": scenario.seed,
            "n_agents": scenario.n_agents,
            "alpha": scenario.tuning.alpha,
            "K_diag": [float(x) for x in scenario.tuning.K.diagonal()],
            "B_diag": [float(x) for x in scenario.tuning.B.diagonal()],
            "operator": scenario.operator.get("kind", "none"),
            **result.metrics,
            "wall_time_s": round(time.monotonic() - wall_start, 3),
        }
        write_json(stage / "metrics.json", metrics)
        write_json(stage / "scenario.resolved.json", dict(scenario.values))
        write_timeseries(stage / "timeseries.csv", TIMESERIES_COLUMNS, recorder.timeseries())
        traj = recorder.trajectories()
        if traj is not None:
            write_trajectories(stage / "trajectories.npz", traj)
        if plots:
            try:
                from scenarios.plots import plot_run
            except ImportError as exc:  # matplotlib missing: keep the run, say so once
                plot_run = None
                print(f"run: plots skipped: {missing_extra(exc) or exc} (swarmgcs plot {out_dir} draws them later)",
                      file=sys.stderr)
            if plot_run is not None:
                plot_run(stage)
        log.info("run %s: done in %.1f s wall", scenario.name, time.monotonic() - wall_start)
    return metrics


def run(args: argparse.Namespace) -> int:
    if args.list_keys:
        _print_keys()
        return 0
    if not args.scenario:
        print("swarmgcs run: a scenario file or name is required (e.g. canyon or scenarios/canyon.toml)", file=sys.stderr)
        return 2
    try:
        overrides = parse_overrides(args.overrides)
        if args.seed is not None:
            overrides["run.seed"] = args.seed
        name = Path(args.scenario).stem
        out_dir = args.out or Path("runs") / f"{name}-{args.backend}"
        metrics = execute(args.scenario, backend=args.backend, out_dir=out_dir, overrides=overrides,
                          speed_factor=args.speed_factor, plots=not args.no_plots, quiet=args.quiet,
                          record_path=args.record)
    except ScenarioError as exc:
        print(f"swarmgcs run: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        from gcs.loop.sitl_backend import SitlBringUpError  # only the sitl backend raises it

        if not isinstance(exc, SitlBringUpError):
            raise
        print(f"swarmgcs run: the fleet could not be brought up: {exc}", file=sys.stderr)
        return 1
    summary = ", ".join(
        f"{k}={metrics[k]:.3g}" if isinstance(metrics.get(k), float) else f"{k}={metrics.get(k)}"
        for k in ("p_group_mean", "m_group_mean", "min_separation_m", "safety_events", "traversed")
    )
    print(f"wrote {out_dir}/ (metrics.json, timeseries.csv): {summary}")
    return 0
