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
    vehicle_spec,
)

OPERATOR_KINDS = ("keyboard", "openvr", "replay", "canyon", "pulse", "hold", "none")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_fleet_arguments(parser)  # --embedded/--connect, --model, --scenario, ... (apps/live.py)
    parser.add_argument("--operator", nargs="+", metavar="KIND", default=None,
                        help="who steers: keyboard (default), openvr, replay FILE, canyon, pulse, hold, none")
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
    made = make_operator_source(op_cfg, scenario.environment, scenario.seed)
    source = SourceTap(made, op_cfg["kind"]) if made is not None else None
    run_dir = args.out or Path("runs") / time.strftime("console-%Y%m%d-%H%M%S", time.gmtime())
    run_dir.mkdir(parents=True, exist_ok=True)
    embedded = args.embedded is not None
    cfg = GcsPortConfig(gcs=gcs_config(args, scenario.seed, run_dir=run_dir, preflight=scenario.preflight), params=scenario.params,
                        environment=scenario.environment, tuning=scenario.tuning, source=source,
                        vehicles=vehicle_spec(args), expect_vehicles=args.embedded if embedded else args.expect,
                        on_quit=QuitPolicy(args.on_quit), run_dir=run_dir, operator=op_cfg, seed=scenario.seed,
                        vehicles_stderr=run_dir / "vehicles.stderr" if embedded else None,
                        web=_web_options(args))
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
