"""``swarmgcs view``: the 3-D view (and WebXR input) in the browser.

    swarmgcs view --embedded 16 --autostart                  # 16 point vehicles, swarm started
    swarmgcs view --scenario scenarios/canyon.toml --embedded 16 --autostart
    swarmgcs view --connect --expect 16                      # vehicles already on PX4's ports
    swarmgcs view --embedded 16 --host 0.0.0.0 --allow-remote --tls  # a headset on the LAN: HTTPS

Prints ``view: URL`` once the page is served and ``ready: N vehicles`` once they are aligned;
open the URL in a browser (a WebXR browser on a headset offers "Enter VR"). The operator is
``webxr`` unless ``--operator`` says otherwise. Ctrl-C (or ``--duration``) stops; vehicles that
``--connect`` found in the air are landed on the way out unless ``--on-quit none``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
import tempfile
from pathlib import Path
from typing import Any

from gcs.frames import GeoPoint
from gcs.loop import Gcs, GcsConfig, LinkConfig, LoopConfig
from gcs.loop.link_options import add_link_arguments, link_options
from gcs.loop.vehicles_proc import VehicleLaunchError, VehicleSpec, VehiclesProcess
from gcs.types import CouzinParams, Environment, Tuning
from px4_contract import DEFAULT_HOME

from .server import is_loopback, start_web
from .tls import TlsError, add_tls_arguments, tls_from_args

OPERATORS = ("webxr", "gamepad", "none", "hold", "canyon", "openvr")


class BadInput(ValueError):
    pass


def add_arguments(parser: argparse.ArgumentParser) -> None:
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--embedded", type=int, metavar="N", default=None,
                       help="start N simulated vehicles (swarmgcs vehicles) and attach to them")
    where.add_argument("--connect", action="store_true", help="attach to vehicles already on PX4 SITL's ports")
    parser.add_argument("--model", choices=["point", "f450"], default="point", help="embedded vehicles' model")
    parser.add_argument("--scenario", type=Path, default=None,
                        help="take the swarm parameters, environment (walls, geofence) and tuning from this file")
    parser.add_argument("--operator", choices=OPERATORS, default="webxr",
                        help="who steers (default webxr: the page's XR controllers; gamepad: a pad in the page)")
    parser.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1)")
    parser.add_argument("--allow-remote", action="store_true",
                        help="needed to bind beyond loopback; control then needs the printed token")
    parser.add_argument("--port", type=int, default=8765, help="HTTP/WebSocket port (0: any free port)")
    parser.add_argument("--rate-hz", type=float, default=30.0, help="frames per second sent to each page")
    parser.add_argument("--speed-factor", type=float, default=1.0, help="simulated time per wall-clock time")
    parser.add_argument("--expect", type=int, default=None, metavar="N", help="with --connect: wait for N vehicles")
    parser.add_argument("--autostart", action="store_true", help="arm, take off and start the swarm once ready")
    parser.add_argument("--takeoff-alt", type=float, default=10.0, help="take-off height (m)")
    parser.add_argument("--on-quit", choices=["land", "none"], default="land",
                        help="with --connect: what quitting does to a running swarm (default land)")
    parser.add_argument("--port-offset", type=int, default=0, help="add this to every MAVLink port (tests)")
    add_link_arguments(parser)
    parser.add_argument("--seed", type=int, default=None, help="random seed (default the scenario's, or 0)")
    parser.add_argument("--duration", type=float, default=None, metavar="SECONDS",
                        help="stop after SECONDS (tests, CI); default: until Ctrl-C")
    add_tls_arguments(parser, prefix="")
    parser.add_argument("--dist", type=Path, default=None, help="serve the page from this folder (default: the bundle inside the package, gcs/web/static)")


def _scenario(args: argparse.Namespace) -> tuple[CouzinParams, Environment, Tuning, dict[str, Any] | None, int]:
    if args.scenario is None:
        return (CouzinParams(dr_o=6.0, dr_a=14.0), Environment(ground=True, ceiling_d_m=-60.0, min_separation_m=1.0),
                Tuning(5.0, 1.0, 0.5), None, 0 if args.seed is None else args.seed)
    from scenarios.config import ScenarioError, load_scenario

    try:
        sc = load_scenario(args.scenario)
    except ScenarioError as exc:
        raise BadInput(str(exc)) from None
    except FileNotFoundError:
        raise BadInput(f"{args.scenario}: no such scenario file") from None
    seed = args.seed if args.seed is not None else int(sc.values.get("run.seed", 0))
    return sc.couzin, sc.environment, sc.tuning, dict(sc.operator), seed


def _check(args: argparse.Namespace) -> None:
    if args.embedded is None and not args.connect:
        raise BadInput("say where the vehicles are: --embedded N (start them) or --connect (attach)")
    if args.embedded is not None and not 1 <= args.embedded <= 254:
        raise BadInput(f"--embedded: expected 1..254 vehicles, got {args.embedded}")
    if not is_loopback(args.host) and not args.allow_remote:
        raise BadInput(f"--host {args.host}: beyond loopback; add --allow-remote (control then needs the token)")
    if not 0 <= args.port <= 65535:
        raise BadInput(f"--port: expected 0..65535, got {args.port}")
    if not 1.0 <= args.rate_hz <= 120.0:
        raise BadInput(f"--rate-hz: expected 1..120, got {args.rate_hz}")
    if not args.speed_factor > 0:
        raise BadInput(f"--speed-factor: expected a number > 0, got {args.speed_factor}")
    if args.duration is not None and not args.duration > 0:
        raise BadInput(f"--duration: expected seconds > 0, got {args.duration}")
    try:
        link_options(args)
    except ValueError as exc:
        raise BadInput(str(exc)) from None


def _source(kind: str, scenario_op: dict[str, Any] | None, environment: Environment, seed: int) -> Any:
    if kind == "none":
        return None
    from vr_input import OperatorConfigError, SourceUnavailableError, make_source

    cfg = dict(scenario_op) if scenario_op and scenario_op.get("kind") == kind else {"kind": kind}
    try:
        return make_source(cfg, environment=environment, seed=seed)
    except (OperatorConfigError, SourceUnavailableError) as exc:
        raise BadInput(f"--operator {kind}: {exc}") from None


async def _serve(args: argparse.Namespace) -> int:
    params, environment, tuning, scenario_op, seed = _scenario(args)
    ssl_context = tls_from_args(args, print_to=lambda line: print(f"view: {line}", flush=True))
    source = _source(args.operator, scenario_op, environment, seed)
    embedded = args.embedded is not None
    link = LinkConfig(host="127.0.0.1" if embedded else "0.0.0.0", port_offset=args.port_offset,
                      **link_options(args).config_kwargs())  # type: ignore[arg-type]
    reference = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m) if embedded else None
    config = GcsConfig(link=link, loop=LoopConfig(seed=seed), reference=reference, speed_factor=args.speed_factor)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    if args.duration is not None:
        loop.call_later(args.duration, stop.set)
    vehicles: VehiclesProcess | None = None
    with tempfile.TemporaryDirectory(prefix="swarmgcs-view-") as tmp:
        gcs = Gcs.open(config, params=params, environment=environment, tuning=tuning, source=source)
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
                spec = VehicleSpec(count=args.embedded, model=args.model, speed_factor=args.speed_factor,
                                   port_offset=args.port_offset)
                vehicles = VehiclesProcess(spec, stderr_path=Path(tmp) / "vehicles.stderr")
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
            if not embedded and args.on_quit == "land" and gcs.snapshot() is not None and gcs.snapshot().swarm_running:
                with contextlib.suppress(Exception):
                    print(f"quit: {(await gcs.land_all()).describe()}", flush=True)
            await gcs.close()
            if vehicles is not None:
                await vehicles.stop()
            if source is not None:
                source.close()
    return 0


def run(args: argparse.Namespace) -> int:
    try:
        _check(args)
        return asyncio.run(_serve(args))
    except (BadInput, TlsError) as exc:
        print(f"swarmgcs view: {exc}", file=sys.stderr)
        return 2
