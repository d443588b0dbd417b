"""``swarmgcs view``: the 3-D view (and WebXR or gamepad input) in the browser.

    swarmgcs view --embedded 16 --autostart                  # 16 F450s, swarm started
    swarmgcs view --scenario scenarios/canyon.toml --embedded 16 --autostart
    swarmgcs view --connect --expect 16                      # vehicles already on PX4's ports
    swarmgcs view --embedded 16 --host 0.0.0.0 --allow-remote --tls  # a headset on the LAN: HTTPS

Prints ``view: URL`` once the page is served and ``ready: N vehicles`` once they are aligned;
open the URL in a browser (a WebXR browser on a headset offers "Enter VR"). The operator is
``webxr`` unless ``--operator`` says otherwise. Ctrl-C (or ``--duration``) stops; vehicles that
``--connect`` found in the air are landed (``--on-quit hold``: held) on the way out unless
``--on-quit none``; a land that fails or is not acknowledged is reported and the exit status is 1.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
import tempfile
from pathlib import Path

from gcs.loop import Gcs
from gcs.loop.quit import QuitPolicy, apply_quit_policy
from gcs.loop.vehicles_proc import VehicleLaunchError, VehiclesProcess
from gcs.web.policy import is_loopback
from gcs.web.server import start_web
from gcs.web.tls import TlsError, add_tls_arguments, tls_from_args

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

OPERATORS = ("webxr", "gamepad", "none", "hold", "canyon", "openvr")
QUIT_TIMEOUT_S = 10.0  # as the console's (gcs.console.port_config.GcsPortConfig.quit_timeout_s)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_fleet_arguments(parser)  # --embedded/--connect, --model, --scenario, ... (apps/live.py)
    parser.add_argument("--operator", choices=OPERATORS, default="webxr",
                        help="who steers (default webxr: the page's XR controllers; gamepad: a pad in the page)")
    parser.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1)")
    parser.add_argument("--allow-remote", action="store_true",
                        help="needed to bind beyond loopback; control then needs the printed token")
    parser.add_argument("--port", type=int, default=8765, help="HTTP/WebSocket port (0: any free port)")
    parser.add_argument("--rate-hz", type=float, default=30.0, help="frames per second sent to each page")
    parser.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                        help="stop after SECONDS (tests, CI); default: until Ctrl-C")
    add_tls_arguments(parser, prefix="")
    parser.add_argument("--dist", type=Path, default=None, help="serve the page from this folder (default: the bundle inside the package, gcs/web/static)")


def _check(args: argparse.Namespace) -> None:
    check_fleet_arguments(args)
    refuse_log_sizes(args, "the view writes no tlogs and no tick log (the console does: swarmgcs console --web)")
    if not is_loopback(args.host) and not args.allow_remote:
        raise BadInput(f"--host {args.host}: beyond loopback; add --allow-remote (control then needs the token)")
    if not 0 <= args.port <= 65535:
        raise BadInput(f"--port: expected 0..65535, got {args.port}")
    if not 1.0 <= args.rate_hz <= 120.0:
        raise BadInput(f"--rate-hz: expected 1..120, got {args.rate_hz}")
    if args.duration is not None and not args.duration > 0:
        raise BadInput(f"--duration: expected seconds > 0, got {args.duration}")


async def _serve(args: argparse.Namespace) -> int:
    scenario = load_live_scenario(args.scenario, args.seed)
    ssl_context = tls_from_args(args, print_to=lambda line: print(f"view: {line}", flush=True))
    op_cfg = operator_config([args.operator], scenario.operator, kinds=OPERATORS, default="webxr")
    source = make_operator_source(op_cfg, scenario.environment, scenario.seed)
    embedded = args.embedded is not None
    config = gcs_config(args, scenario.seed, preflight=scenario.preflight)
    environment = scenario.environment
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    if args.duration is not None:
        loop.call_later(args.duration, stop.set)
    vehicles: VehiclesProcess | None = None
    quit_failed = False
    with tempfile.TemporaryDirectory(prefix="swarmgcs-view-") as tmp:
        gcs = Gcs.open(config, params=scenario.params, environment=environment, tuning=scenario.tuning,
                       source=source)
        await gcs.start()
        web = None
        try:
            try:
                web = await start_web(gcs, args.host, args.port, environment=environment, allow_remote=args.allow_remote,
                                      rate_hz=args.rate_hz, dist_dir=args.dist, operator_kind=args.operator,
                                      ssl_context=ssl_context)
            except OSError as exc:
                print(f"swarmgcs view: cannot serve on {args.host}:{args.port}: {exc.strerror or exc}", file=sys.stderr)
                return 2
            print(f"view: {web.url}", flush=True)
            if web.token:
                print(f"view: access token {web.token} (control messages without it are refused)", flush=True)
            if not web.bundle_built:
                print("view: the page's bundle is not built (gcs/web/static); the page says how to build it", flush=True)
            if embedded:
                vehicles = VehiclesProcess(vehicle_spec(args), stderr_path=Path(tmp) / "vehicles.stderr")
                try:
                    await vehicles.start()
                except VehicleLaunchError as exc:
                    print(f"swarmgcs view: {exc}", file=sys.stderr)
                    return 1
            expect = args.embedded if embedded else args.expect
            if expect:
                try:
                    ids = await gcs.wait_for_vehicles(expect, timeout_s=60.0)
                except TimeoutError:
                    print(f"swarmgcs view: {expect} vehicles not heard and aligned within 60 s", file=sys.stderr)
                    return 1
                print(f"ready: {len(ids)} vehicles", flush=True)
            if args.autostart:
                steps = (("arm", gcs.arm_all), ("takeoff", lambda: gcs.takeoff_all(args.takeoff_alt)),
                         ("swarm", gcs.start_swarm))
                for what, verb in steps:
                    result = await verb()
                    print(f"{what}: {result.describe()}" if not result.ok else f"{what}: ok", flush=True)
                    if not result.ok:
                        break
            await stop.wait()
        finally:
            if web is not None:
                await web.close()
            if not embedded:  # an embedded fleet stops with its processes
                quit_failed = not await _quit(gcs, QuitPolicy(args.on_quit))
            await gcs.close()
            if vehicles is not None:
                await vehicles.stop()
            if source is not None:
                source.close()
    return 1 if quit_failed else 0


async def _quit(gcs: Gcs, policy: QuitPolicy) -> bool:
    """Apply the quit policy to vehicles still in the air (the console's rule, gcs/loop/quit.py)
    and say how it went; False (reported on stderr) when it was refused or not acknowledged."""
    try:
        result = await apply_quit_policy(gcs, policy, QUIT_TIMEOUT_S)
    except TimeoutError:
        print(f"swarmgcs view: on quit: {policy} not acknowledged within {QUIT_TIMEOUT_S:g} s", file=sys.stderr)
        return False
    if result is None:
        return True
    print(f"quit: {result.describe()}", flush=True)
    if not result.ok:
        print(f"swarmgcs view: on quit: {policy} failed: {result.describe()}", file=sys.stderr)
    return result.ok


def run(args: argparse.Namespace) -> int:
    try:
        _check(args)
        return asyncio.run(_serve(args))
    except (BadInput, TlsError) as exc:
        print(f"swarmgcs view: {exc}", file=sys.stderr)
        return 2
