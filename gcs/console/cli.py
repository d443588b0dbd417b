"""``swarmgcs console``: the operator console (Textual) on top of the loop.

    swarmgcs console --embedded 16                      # starts 16 F450 stand-ins itself
    swarmgcs console --embedded 4 --model point --operator keyboard
    swarmgcs console --connect                          # vehicles already on PX4's ports
    swarmgcs console --scenario scenarios/canyon.toml --embedded 16 --operator canyon

Results (the loop's per-tick log ``ticks.jsonl``, the operator log ``operator.jsonl``, tlogs, the
vehicles' stderr) go to ``--out`` (default ``runs/console-<UTC time>/``). Bad input exits 2 with
one line.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path
from typing import Any

from gcs.frames import GeoPoint
from gcs.logs import run_log
from gcs.loop import GcsConfig, LinkConfig
from gcs.loop.link_options import LinkOptions, add_link_arguments, link_options
from gcs.loop.runner import LoopConfig
from gcs.loop.vehicles_proc import VehicleSpec
from gcs.targets import Groups
from gcs.types import CouzinParams, Environment, Tuning
from gcs.web.tls import TlsError, add_tls_arguments, tls_files_from_args
from px4_contract import DEFAULT_HOME

from .app import make_console
from .keymap_file import KeymapError, resolve_keymap
from .port import GcsPort, GcsPortConfig, PortStatus, QuitPolicy, SourceTap, WebOptions
from .proc_port import ProcessPort
from .screens.main import ConsoleSettings

OPERATOR_KINDS = ("keyboard", "openvr", "replay", "canyon", "pulse", "hold", "none")


class BadInput(ValueError):
    pass


def add_arguments(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--embedded", type=int, metavar="N", default=None,
                       help="start N simulated vehicles (swarmgcs vehicles) and attach to them")
    where.add_argument("--connect", action="store_true",
                       help="attach to vehicles already running on PX4 SITL's ports (ours or PX4's)")
    parser.add_argument("--model", choices=["f450", "point"], default="f450", help="embedded vehicles' model")
    parser.add_argument("--operator", nargs="+", metavar="KIND", default=None,
                        help="who steers: keyboard (default), openvr, replay FILE, canyon, pulse, hold, none")
    parser.add_argument("--scenario", type=Path, default=None,
                        help="take the swarm parameters, environment, tuning and operator from this file")
    parser.add_argument("--speed-factor", type=float, default=1.0, help="simulated time per wall-clock time")
    parser.add_argument("--expect", type=int, default=None, metavar="N",
                        help="with --connect: wait (bounded) for N vehicles before reporting ready")
    parser.add_argument("--on-quit", choices=[p.value for p in QuitPolicy], default=QuitPolicy.LAND.value,
                        help="what quitting does to vehicles in the air (default land)")
    parser.add_argument("--takeoff-alt", type=float, default=10.0, help="take-off height of the lowest vehicle (m)")
    parser.add_argument("--autostart", action="store_true", help="arm, take off and start the swarm once ready")
    parser.add_argument("--override-preflight", action="store_true",
                        help="start the swarm even when a vehicle would not fail safe (pre-flight check refused it)")
    parser.add_argument("--out", type=Path, default=None, help="run directory (default runs/console-<time>)")
    parser.add_argument("--seed", type=int, default=None, help="random seed (default the scenario's, or 0)")
    parser.add_argument("--port-offset", type=int, default=0, help="add this to every port (tests)")
    add_link_arguments(parser)
    parser.add_argument("--loop-in", choices=["process", "thread"], default="process",
                        help="run the loop in a child process (default: the UI cannot delay a tick) or a thread")
    parser.add_argument("--headless", type=float, default=None, metavar="SECONDS",
                        help="no terminal: run the console headless for SECONDS, then quit (CI, tests)")
    parser.add_argument("--web", action="store_true",
                        help="also serve the 3-D view (swarmgcs view) from the loop; its URL is in the event log")
    parser.add_argument("--web-host", default="127.0.0.1", help="--web: address to bind (beyond loopback needs --allow-remote)")
    parser.add_argument("--web-port", type=int, default=8765, help="--web: port (0: any free port)")
    parser.add_argument("--allow-remote", action="store_true",
                        help="--web: allow binding beyond loopback; control then needs the printed token")
    add_tls_arguments(parser)  # --tls, --cert, --key for --web (gcs/web/tls.py)
    parser.add_argument("--keymap", type=Path, default=None, metavar="FILE",
                        help="remap keys by binding id (TOML [keys] table; default "
                             "$XDG_CONFIG_HOME/swarmgcs/keymap.toml if there; docs/console.md)")


def operator_config(tokens: list[str] | None, scenario_operator: dict[str, Any] | None) -> dict[str, Any]:
    if tokens is None:
        if scenario_operator and scenario_operator.get("kind", "none") != "none":
            return dict(scenario_operator)
        return {"kind": "keyboard"}
    kind, rest = tokens[0], tokens[1:]
    if kind not in OPERATOR_KINDS:
        raise BadInput(f"--operator: expected one of {', '.join(OPERATOR_KINDS)}, got {kind!r}")
    if kind == "replay":
        if len(rest) != 1:
            raise BadInput("--operator replay: expected one FILE (a .jsonl recording)")
        return {"kind": "replay", "file": rest[0]}
    if rest:
        raise BadInput(f"--operator {kind}: takes no further value, got {' '.join(rest)!r}")
    if scenario_operator and scenario_operator.get("kind") == kind:
        return dict(scenario_operator)
    return {"kind": kind}


def _link_options(args: argparse.Namespace) -> LinkOptions:
    try:
        return link_options(args)
    except ValueError as exc:
        raise BadInput(str(exc)) from None


def build(args: argparse.Namespace) -> tuple[GcsPortConfig, ConsoleSettings, Path]:
    if args.embedded is None and not args.connect:
        raise BadInput("say where the vehicles are: --embedded N (start them) or --connect (attach)")
    if args.embedded is not None and not 1 <= args.embedded <= 254:
        raise BadInput(f"--embedded: expected 1..254 vehicles, got {args.embedded}")
    if not args.speed_factor > 0:
        raise BadInput(f"--speed-factor: expected a number > 0, got {args.speed_factor}")
    try:
        keymap, keymap_file = resolve_keymap(getattr(args, "keymap", None))
    except KeymapError as exc:
        raise BadInput(str(exc)) from None
    _link_options(args)  # bad --mav-sysid/--mav-compid before anything starts
    if args.web and args.web_host not in ("127.0.0.1", "localhost", "::1") and not args.allow_remote:
        raise BadInput(f"--web-host {args.web_host}: beyond loopback needs --allow-remote (control then needs a token)")
    scenario = None
    if args.scenario is not None:
        from scenarios.config import ScenarioError, load_scenario
        try:
            scenario = load_scenario(args.scenario)
        except ScenarioError as exc:
            raise BadInput(str(exc)) from None
        except FileNotFoundError:
            raise BadInput(f"{args.scenario}: no such scenario file") from None
    params = scenario.couzin if scenario else CouzinParams(dr_o=6.0, dr_a=14.0)
    environment = scenario.environment if scenario else Environment(ground=True, ceiling_d_m=-60.0,
                                                                     min_separation_m=1.0)
    tuning = scenario.tuning if scenario else Tuning(5.0, 1.0, 0.5)
    seed = args.seed if args.seed is not None else int(scenario.values.get("run.seed", 0)) if scenario else 0
    op_cfg = operator_config(args.operator, dict(scenario.operator) if scenario else None)
    source = None
    if op_cfg["kind"] != "none":
        from vr_input import OperatorConfigError, SourceUnavailableError, make_source
        try:
            source = SourceTap(make_source(op_cfg, environment=environment, seed=seed), op_cfg["kind"])
        except (OperatorConfigError, SourceUnavailableError) as exc:
            raise BadInput(f"--operator {op_cfg['kind']}: {exc}") from None
    run_dir = args.out or Path("runs") / time.strftime("console-%Y%m%d-%H%M%S", time.gmtime())
    run_dir.mkdir(parents=True, exist_ok=True)
    embedded = args.embedded is not None
    link = LinkConfig(host="127.0.0.1" if embedded else "0.0.0.0", port_offset=args.port_offset,
                      tlog_dir=run_dir / "tlogs", **_link_options(args).config_kwargs())  # type: ignore[arg-type]
    reference = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m) if embedded else None
    gcs = GcsConfig(link=link, loop=LoopConfig(log_path=run_dir / "ticks.jsonl", seed=seed), reference=reference,
                    speed_factor=args.speed_factor, override_preflight=args.override_preflight)
    vehicles = (VehicleSpec(count=args.embedded, model=args.model, speed_factor=args.speed_factor,
                            port_offset=args.port_offset) if embedded else None)
    cfg = GcsPortConfig(gcs=gcs, params=params, environment=environment, tuning=tuning, source=source,
                        vehicles=vehicles, expect_vehicles=args.embedded if embedded else args.expect,
                        on_quit=QuitPolicy(args.on_quit), run_dir=run_dir, operator=op_cfg, seed=seed,
                        vehicles_stderr=run_dir / "vehicles.stderr" if embedded else None,
                        web=_web_options(args))
    where = f"{args.embedded} embedded {args.model}" if embedded else "connected"
    settings = ConsoleSettings(takeoff_alt_m=args.takeoff_alt, on_quit=args.on_quit, autostart=args.autostart,
                               auto_quit_s=args.headless, keymap=tuple(keymap.items()),
                               keymap_file=str(keymap_file or ""), groups=scenario.groups if scenario else Groups(),
                               title=f"swarmgcs console · {where} · operator {op_cfg['kind']}")
    return cfg, settings, run_dir


def _web_options(args: argparse.Namespace) -> WebOptions | None:
    if not args.web:
        if args.tls or args.tls_cert is not None:
            raise BadInput("--tls/--cert/--key serve the 3-D view: add --web")
        return None
    files = tls_files_from_args(args)  # made (or checked) here; the loop's process serves with it
    return WebOptions(args.web_host, args.web_port, args.allow_remote, tls_cert=files.cert if files else None,
                      tls_key=files.key if files else None)


def run(args: argparse.Namespace) -> int:
    try:
        cfg, settings, run_dir = build(args)
    except (BadInput, TlsError) as exc:
        print(f"swarmgcs console: {exc}", file=sys.stderr)
        return 2
    if args.loop_in == "process":
        if cfg.source is not None:
            cfg.source.close()  # checked here (bad input exits 2); the loop process builds its own
        port: GcsPort | ProcessPort = ProcessPort(cfg)
    else:
        port = GcsPort(cfg)
    # run_dir/swarmgcs.log for this process and the loop/vehicles children; the full-screen
    # console owns the terminal, so log lines reach stderr only when headless
    with run_log(run_dir, stderr=args.headless is not None):
        port.start()
        app = make_console(port, settings, oplog_path=run_dir / "operator.jsonl")
        try:
            if args.headless is not None:
                app.run(headless=True, size=(160, 50))
            else:
                app.run()
        finally:
            port.close()
    with contextlib.suppress(Exception):
        app.oplog.close()
    snap = port.latest()
    if snap is not None:
        print(f"console: last tick {snap.tick} at t={snap.t_s:.1f} s: {snap.fleet.n} vehicles, "
              f"{int(snap.members.sum())} in the swarm, p_group={snap.polarisation:.2f}, "
              f"min_separation_m={snap.min_separation_m:.2f}")
    if port.quit_result is not None:
        print(f"console: on quit: {port.quit_result.describe()}")
    print(f"console: logs in {run_dir}/ (ticks.jsonl, operator.jsonl, tlogs/, swarmgcs.log)")
    if port.status == PortStatus.FAILED:
        print(f"swarmgcs console: {port.status_detail}", file=sys.stderr)
        return 1
    return 0
