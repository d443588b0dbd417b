"""``swarmgcs console``: the operator console (Textual) on top of the loop.

    swarmgcs console --embedded 16                      # starts 16 F450 stand-ins itself
    swarmgcs console --embedded 4 --model point --operator keyboard
    swarmgcs console --connect                          # vehicles already on PX4's ports
    swarmgcs console --scenario scenarios/canyon.toml --embedded 16 --operator canyon
    swarmgcs console --backend kinematic --scenario canyon_milling --operator keyboard   # the model itself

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

from gcs.console.app import make_console
from gcs.console.keymap_file import KeymapError, resolve_keymap
from gcs.console.port import GcsPort
from gcs.console.port_api import PortStatus
from gcs.console.port_config import GcsPortConfig, SourceTap, WebOptions
from gcs.console.proc_port import ProcessPort
from gcs.console.screens.main import ConsoleSettings
from gcs.logs import run_log
from gcs.loop.quit import QuitPolicy
from gcs.web.tls import TlsError, add_tls_arguments, tls_files_from_args

from apps.live import (
    BadInput,
    add_fleet_arguments,
    check_fleet_arguments,
    gcs_config,
    load_live_scenario,
    make_operator_source,
    operator_config,
    refuse_log_sizes,
    vehicle_spec,
)

OPERATOR_KINDS = ("keyboard", "gamepad", "webxr", "openvr", "replay", "canyon", "pulse", "hold", "none")
BROWSER_KINDS = ("gamepad", "webxr")  # read in the 3-D view's page: they need --web


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_fleet_arguments(parser)  # --embedded/--connect, --model, --scenario, ... (apps/live.py)
    parser.add_argument("--backend", choices=["mavlink", "kinematic"], default="mavlink",
                        help="mavlink (default): vehicles over MAVLink (--embedded or --connect); kinematic: the "
                             "scenario's model itself, stepped as swarmgcs run steps it (needs --scenario), its "
                             "recording replaying to the same flight")
    parser.add_argument("--operator", nargs="+", metavar="KIND", default=None,
                        help="who steers: keyboard (default), gamepad (in the --web page), gamepad evdev [DEVICE] "
                             "(a pad on this host), webxr (--web), openvr, replay FILE, canyon, pulse, hold, none")
    parser.add_argument("--out", type=Path, default=None, help="run directory (default runs/console-<time>)")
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


def build(args: argparse.Namespace) -> tuple[GcsPortConfig, ConsoleSettings, Path]:
    check_fleet_arguments(args)
    try:
        keymap, keymap_file = resolve_keymap(getattr(args, "keymap", None))
    except KeymapError as exc:
        raise BadInput(str(exc)) from None
    if args.web and args.web_host not in ("127.0.0.1", "localhost", "::1") and not args.allow_remote:
        raise BadInput(f"--web-host {args.web_host}: beyond loopback needs --allow-remote (control then needs a token)")
    scenario = load_live_scenario(args.scenario, args.seed)
    op_cfg = operator_config(args.operator, scenario.operator, kinds=OPERATOR_KINDS, default="keyboard")
    if op_cfg["kind"] in BROWSER_KINDS and op_cfg.get("input", "browser") == "browser" and not args.web:
        raise BadInput(f"--operator {op_cfg['kind']}: read in the 3-D view's page: add --web"
                       + (" (or --operator gamepad evdev for a pad on this host)" if op_cfg["kind"] == "gamepad" else ""))
    made = make_operator_source(op_cfg, scenario.environment, scenario.seed)
    run_dir = args.out or Path("runs") / time.strftime("console-%Y%m%d-%H%M%S", time.gmtime())
    run_dir.mkdir(parents=True, exist_ok=True)
    inputs = run_dir / "inputs.jsonl"  # every sample of the operator: replay it with operator.kind = replay
    # line 1 of the recording says what was flown (the issue-19 header), beside the format's own fields
    header = {"scenario": Path(args.scenario).stem if args.scenario else None, "seed": scenario.seed, "source": op_cfg["kind"],
              "made": f"swarmgcs console, {time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}"}
    source = (SourceTap(made, op_cfg["kind"], record=inputs if args.loop_in == "thread" else None, header=header)
              if made else None)
    embedded = args.embedded is not None
    cfg = GcsPortConfig(gcs=gcs_config(args, scenario.seed, run_dir=run_dir, preflight=scenario.preflight), params=scenario.params,
                        environment=scenario.environment, tuning=scenario.tuning, source=source,
                        vehicles=vehicle_spec(args), expect_vehicles=args.embedded if embedded else args.expect,
                        on_quit=QuitPolicy(args.on_quit), run_dir=run_dir, operator=op_cfg, seed=scenario.seed,
                        vehicles_stderr=run_dir / "vehicles.stderr" if embedded else None,
                        web=_web_options(args), record_inputs=inputs if made is not None else None,
                        record_header=header)
    where = f"{args.embedded} embedded {args.model}" if embedded else "connected"
    settings = ConsoleSettings(takeoff_alt_m=args.takeoff_alt, on_quit=args.on_quit, autostart=args.autostart,
                               auto_quit_s=args.headless, keymap=tuple(keymap.items()),
                               keymap_file=str(keymap_file or ""), groups=scenario.groups,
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


def build_kinematic(args: argparse.Namespace) -> tuple[Any, ConsoleSettings, Path]:
    """``--backend kinematic``: the console on the scenario's model (scenarios/live_kinematic.py)."""
    if args.scenario is None:
        raise BadInput("--backend kinematic: flies a scenario's model: add --scenario FILE (or a shipped name)")
    if args.embedded is not None or args.connect or args.web:
        raise BadInput("--backend kinematic: no vehicles and no 3-D view (--embedded, --connect and --web are for "
                       "the mavlink backend)")
    refuse_log_sizes(args, "for the mavlink backend; --backend kinematic writes no tlogs and no tick log "
                           "(its recording is the flight)")
    if not args.speed_factor > 0:
        raise BadInput(f"--speed-factor: expected a number > 0, got {args.speed_factor}")
    try:
        keymap, keymap_file = resolve_keymap(getattr(args, "keymap", None))
    except KeymapError as exc:
        raise BadInput(str(exc)) from None
    from scenarios.catalog import resolve_scenario
    from scenarios.config import ScenarioError, load_scenario
    from scenarios.live_kinematic import KinematicPort

    try:
        path = resolve_scenario(args.scenario)
        scenario = load_scenario(path, {"run.seed": args.seed} if args.seed is not None else None)
    except (ValueError, ScenarioError) as exc:
        raise BadInput(str(exc)) from None
    op_cfg = operator_config(args.operator, dict(scenario.operator), kinds=OPERATOR_KINDS, default="keyboard")
    if op_cfg["kind"] in BROWSER_KINDS and op_cfg.get("input", "browser") == "browser":
        raise BadInput(f"--operator {op_cfg['kind']}: read in the 3-D view's page, which needs the mavlink backend"
                       + (" (or --operator gamepad evdev for a pad on this host)" if op_cfg["kind"] == "gamepad" else ""))
    made = make_operator_source(op_cfg, scenario.environment, scenario.seed)
    run_dir = args.out or Path("runs") / time.strftime("console-%Y%m%d-%H%M%S", time.gmtime())
    run_dir.mkdir(parents=True, exist_ok=True)
    header = {"scenario": path.stem, "seed": scenario.seed, "source": op_cfg["kind"],
              "made": f"swarmgcs console --backend kinematic, {time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}"}
    source = SourceTap(made, op_cfg["kind"], record=run_dir / "inputs.jsonl", header=header) if made else None
    port = KinematicPort(scenario, source, run_dir=run_dir, speed_factor=args.speed_factor, scenario_file=path)
    settings = ConsoleSettings(on_quit="none", auto_quit_s=args.headless, keymap=tuple(keymap.items()),
                               keymap_file=str(keymap_file or ""),
                               title=f"swarmgcs console · kinematic {path.stem} seed {scenario.seed} · "
                                     f"operator {op_cfg['kind']}")
    return port, settings, run_dir


def run(args: argparse.Namespace) -> int:
    try:
        if args.backend == "kinematic":
            kport, settings, run_dir = build_kinematic(args)
            return _serve(kport, settings, run_dir, args)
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
    return _serve(port, settings, run_dir, args)


def _serve(port: Any, settings: ConsoleSettings, run_dir: Path, args: argparse.Namespace) -> int:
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
    metrics = getattr(port, "metrics", None)
    if metrics is not None:  # the kinematic backend: the flight replayed from its recording
        print(f"console: {run_dir}/metrics.json (the recording replayed): traversed={metrics.get('traversed')} "
              f"traverse_time_s={metrics.get('traverse_time_s')} agents_breached_wall={metrics.get('agents_breached_wall')}")
    kept = [name for name in ("ticks.jsonl", "operator.jsonl", "inputs.jsonl", "replay.toml", "tlogs/", "swarmgcs.log")
            if (run_dir / name.rstrip("/")).exists()]
    print(f"console: logs in {run_dir}/ ({', '.join(kept) or 'none written'})")
    if port.status == PortStatus.FAILED:
        print(f"swarmgcs console: {port.status_detail}", file=sys.stderr)
        return 1
    return 0
