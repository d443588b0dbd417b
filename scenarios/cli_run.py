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
from gcs.loop.link_options import add_link_arguments, link_options
from scenarios.config import SCHEMA, ScenarioError, load_scenario, parse_overrides

__all__ = ["add_arguments", "run", "execute", "sitl_speed_factor"]

SITL_SPEED_LOCKSTEP = 10.0  # lockstep's default ceiling: 16 F450s + the GCS reach it on a quiet 2-core box


def sitl_speed_factor(speed_factor: float | None, lockstep: bool) -> float:
    """The speed factor a sitl run uses: as given, else lockstep's ceiling, else real time."""
    if speed_factor is not None:
        return speed_factor
    return SITL_SPEED_LOCKSTEP if lockstep else 1.0

log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", help="scenario TOML file, or a shipped scenario's name (canyon, milling, ...; docs/scenarios.md)")
    parser.add_argument("--backend", choices=("kinematic", "sitl"), default="kinematic",
                        help="kinematic: the model alone (fast); sitl: simulated vehicles over MAVLink")
    parser.add_argument("--out", type=Path, help="run directory to write (default runs/<scenario>-<backend>)")
    parser.add_argument("--seed", type=int, help="override run.seed")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scenario key with a TOML value, e.g. --set swarm.dr_o=2 (repeatable)")
    parser.add_argument("--speed-factor", type=float, default=None,
                        help="sitl: simulated time runs up to this many times faster than real time "
                             f"(default {SITL_SPEED_LOCKSTEP:g} in lockstep, 1 without)")
    parser.add_argument("--lockstep", action=argparse.BooleanOptionalAction, default=True,
                        help="sitl: the GCS and the vehicles on one clock: exact rates, never a late tick, "
                             "as fast as the CPUs allow up to --speed-factor (default on)")
    parser.add_argument("--port-offset", type=int, default=0,
                        help="sitl: add this to every port (beside a real SITL or other runs)")
    parser.add_argument("--record", type=Path, metavar="FILE",
                        help="record the operator's controller samples to FILE (JSONL; replay with operator.kind=replay)")
    parser.add_argument("--no-twin", action="store_true",
                        help="skip the alpha = 0 twin (the same seed without influence) and the retention figures")
    parser.add_argument("--twin-cache", type=Path, metavar="DIR",
                        help="where twins are kept (default $SWARMGCS_TWIN_CACHE or ~/.cache/swarmgcs/twins)")
    parser.add_argument("--no-plots", action="store_true", help="skip the plots")
    parser.add_argument("--quiet", action="store_true", help="no progress output")
    parser.add_argument("--list-keys", action="store_true", help="print every scenario key with its default and exit")
    add_link_arguments(parser)  # the sitl backend's MAVLink link


def _print_keys() -> None:
    for key, spec in SCHEMA.items():
        extra = f" one of {', '.join(spec.choices)}" if spec.choices else (f" {spec.expect}" if spec.expect else "")
        print(f"{key:34s} = {spec.default!r:24s} {spec.help}{extra}")


def execute(scenario_path: str | Path, *, backend: str, out_dir: Path, overrides: dict[str, Any],
            speed_factor: float = 1.0, plots: bool = True, quiet: bool = False,
            record_path: Path | None = None, sitl_options: Any = None, twin: bool = True,
            twin_cache: Path | None = None) -> dict[str, Any]:
    """Run one scenario and write its directory; returns the metrics. Raises ScenarioError on bad input.

    With ``twin`` (and an operator and alpha > 0) the alpha = 0 twin of the same seed is flown
    on the same backend, or found in ``twin_cache`` (scenarios.twin), and the retention figures
    against it join the metrics (gcs.loop.retention)."""
    from scenarios.output import staged_run_dir, write_json, write_timeseries, write_trajectories
    from gcs.loop.metrics import TIMESERIES_COLUMNS
    from scenarios.progress import Progress

    scenario = load_scenario(scenario_path, overrides)
    progress = Progress(f"{scenario.name} ({backend})", scenario.duration_s, enabled=not quiet)
    wall_start = time.monotonic()
    with staged_run_dir(out_dir) as stage, run_log(stage):  # DIR/swarmgcs.log, beside tlogs/
        log.info("run %s: backend %s, %d agents, %.1f s simulated, out %s", scenario.name, backend,
                 scenario.n_agents, scenario.duration_s, out_dir)
        from gcs.loop.retention import run_arrays, save_arrays
        from scenarios import twin as twins

        ret = None
        if backend == "kinematic" and twin:
            result, arrays, ret = twins.kinematic_with_twin(scenario_path, overrides, twin_cache, progress.update,
                                                            record_path)
        elif backend == "kinematic":
            from scenarios.kinematic import run_kinematic

            result = run_kinematic(scenario, progress=progress.update, record_path=record_path)
            arrays = run_arrays(result.recorder)
        else:
            from gcs.loop.sitl_backend import run_sitl

            # writes DIR/tlogs/ itself; its metrics add vehicles_lost, offboard_dropouts, ...
            kw = {} if sitl_options is None else {"options": sitl_options}  # gcs.loop.sitl_backend.SitlOptions
            result = run_sitl(scenario, stage, speed_factor=speed_factor, progress=progress.update, **kw)
            arrays = run_arrays(result.recorder)
            if twin and twins.wants_twin(scenario):
                def fly_twin(path: str | Path, out: Path, over: dict[str, Any]) -> None:
                    execute(path, backend=backend, out_dir=out, overrides=over, speed_factor=speed_factor,
                            plots=False, quiet=True, sitl_options=sitl_options, twin=False)

                log.info("run %s: flying the alpha = 0 twin (or finding it cached)", scenario.name)
                twin_arrays, twin_metrics, where = twins.ensure_twin(scenario_path, overrides, backend, fly_twin, twin_cache)
                ret = twins.retention_for(arrays, twin_arrays, twin_metrics, where)
        recorder = result.recorder
        save_arrays(stage / "retention.npz", arrays)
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
        if ret is not None:  # the twin's figures replace the during-vs-before ones of the same names
            metrics["nn_ks_during_vs_before"] = metrics.get("nn_ks_during")
            metrics.update(ret)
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
        try:
            link = link_options(args)
        except ValueError as exc:
            print(f"swarmgcs run: {exc}", file=sys.stderr)
            return 2
        sitl_options = None
        if args.backend == "sitl":
            from gcs.loop.sitl_backend import SitlOptions

            sitl_options = SitlOptions(link=link, port_offset=args.port_offset, lockstep=args.lockstep)
        metrics = execute(args.scenario, backend=args.backend, out_dir=out_dir, overrides=overrides,
                          speed_factor=sitl_speed_factor(args.speed_factor, args.lockstep), plots=not args.no_plots,
                          quiet=args.quiet, record_path=args.record, sitl_options=sitl_options,
                          twin=not args.no_twin, twin_cache=args.twin_cache)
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
    for line in result_lines(metrics):
        print(line)
    return 0


def result_lines(metrics: dict[str, Any]) -> list[str]:
    """What ``swarmgcs run`` prints after a run: the influence figures no setting fixes and,
    with a twin, the retention verdict (docs/scenarios.md, "What a run writes")."""
    from gcs.loop.retention import retention_verdict

    def f(key: str, fmt: str = ".3g") -> str:
        v = metrics.get(key)
        return "—" if v is None else (format(v, fmt) if isinstance(v, float) else str(v))

    lines = []
    if metrics.get("engaged_at_s") is not None:
        bind = metrics.get("bound_bind_fraction")
        withheld = bind is not None and bind > 0.5
        lines.append(f"influence: engaged at {f('engaged_at_s', '.1f')} s; bound binds {f('bound_bind_fraction', '.2f')} of "
                     f"agent-ticks; " + ("autonomy figures withheld (a bound decides them)" if withheld else
                                         f"turn_agreement {f('turn_agreement', '.2f')}, intrusion_median "
                                         f"{f('intrusion_median', '.2f')}, autonomy_share_during {f('autonomy_share_during', '.2f')}"))
    if metrics.get("traversed_at_s") is not None or metrics.get("traversed") is not None:
        lines.append(f"task: traversed {f('traversed')} (N-1 beyond the far face at {f('traversed_at_s', '.1f')} s, "
                     f"{f('traverse_after_engage_s', '.1f')} s after engaging); wall contacts "
                     f"{f('wall_contact_agent_steps')} agent-steps; largest_group_share {f('largest_group_share', '.2f')}")
    if metrics.get("retention_window_ticks"):
        rows = retention_verdict(metrics)
        ok = all(r[2] for r in rows if r[2] is not None) and all(r[2] is not None for r in rows)
        lines.append(f"retention against the alpha = 0 twin ({f('retention_window_s', '.1f')} s influenced): "
                     f"{'kept' if ok else 'NOT kept'}")
        lines += [f"  {'ok ' if r[2] else ('-- ' if r[2] is None else 'NO ')} {r[0]}: {r[1]}" for r in rows]
    return lines
