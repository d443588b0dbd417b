"""``swarmgcs run SCENARIO.toml --backend kinematic|sitl --out DIR``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from gcs.loop.link_options import add_link_arguments, link_options
from scenarios.config import SCHEMA, ScenarioError, parse_overrides
from scenarios.run import BACKENDS, SITL_SPEED_LOCKSTEP, execute, sitl_speed_factor

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", nargs="?", help="scenario TOML file, or a shipped scenario's name (canyon, milling, ...; docs/scenarios.md)")
    parser.add_argument("--backend", choices=BACKENDS, default="kinematic",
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
    parser.add_argument("--override-preflight", action="store_true",
                        help="sitl: start the swarm even if a vehicle would not fail safe (the refusal is logged)")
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
        if args.override_preflight and args.backend != "sitl":
            print("swarmgcs run: --override-preflight: only with --backend sitl (the kinematic backend has no vehicles)",
                  file=sys.stderr)
            return 2
        sitl_options = None
        if args.backend == "sitl":
            from scenarios.sitl import SitlOptions

            sitl_options = SitlOptions(link=link, port_offset=args.port_offset, lockstep=args.lockstep,
                                       override_preflight=args.override_preflight)
        metrics = execute(args.scenario, backend=args.backend, out_dir=out_dir, overrides=overrides,
                          speed_factor=sitl_speed_factor(args.speed_factor, args.lockstep), plots=not args.no_plots,
                          quiet=args.quiet, record_path=args.record, sitl_options=sitl_options,
                          twin=not args.no_twin, twin_cache=args.twin_cache)
    except ScenarioError as exc:
        print(f"swarmgcs run: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        from scenarios.sitl import SitlBringUpError  # only the sitl backend raises it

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
