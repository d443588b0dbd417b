"""``swarmgcs vehicles``: start N simulated PX4-like vehicles on PX4 SITL's ports.

One OS process per vehicle by default (``--processes`` packs several into one process, each
sharing that process's asyncio loop). Prints exactly one line ``ready: N vehicles`` once every
vehicle sends heartbeats, and stops every child on SIGINT/SIGTERM. Once ready, a vehicle process
that dies (or is killed alone, to simulate a lost vehicle) is reported on stderr and the others
keep running; the launcher exits when all are gone.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import math
import os
import signal
import sys

from px4_contract import DEFAULT_HOME, PARAMS_BY_NAME, Home
from px4_contract.lockstep import parse_address

STOP_GRACE_S = 5.0
log = logging.getLogger(__name__)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--count", type=int, default=1, help="number of vehicles N (instances 0..N-1)")
    parser.add_argument("--model", choices=["f450", "point"], default="f450", help="dynamics model")
    parser.add_argument("--speed-factor", type=float, default=1.0, help="simulated time per wall-clock time")
    parser.add_argument("--home", default=None, help="grid centre LAT,LON,ALT (default PX4 SITL home)")
    parser.add_argument("--spacing", type=float, default=5.0, help="grid spacing in metres")
    parser.add_argument("--unique-ports", action="store_true", help="API port 14540+i also for i > 9")
    parser.add_argument("--signing-key", default=None, metavar="FILE", help="32-byte MAVLink 2 signing key")
    parser.add_argument("--processes", type=int, default=None,
                        help="number of OS processes (default: one per vehicle)")
    parser.add_argument("--port-offset", type=int, default=0, help="add this to every port (tests)")
    parser.add_argument("--telemetry", choices=["lean", "px4"], default="lean",
                        help="stream rates: lean defaults (cheap at scale) or PX4's own")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="override a PX4 parameter on every vehicle (repeatable)")
    parser.add_argument("--lockstep", default=None, metavar="HOST:PORT",
                        help="step only as far as the GCS's lockstep clock there grants "
                             "(own clock at --speed-factor until it does, and again if it goes quiet)")


def _bad(message: str) -> int:
    print(f"swarmgcs vehicles: {message}", file=sys.stderr)
    return 2


def worker_configs(args: argparse.Namespace, home: Home, params: dict) -> list[dict]:
    processes = args.processes or args.count
    processes = max(1, min(processes, args.count))
    per = math.ceil(args.count / processes)
    groups = [list(range(start, min(start + per, args.count))) for start in range(0, args.count, per)]
    return [{
        "count": args.count, "model": args.model, "instances": group, "speed_factor": args.speed_factor,
        "home": [home.lat_deg, home.lon_deg, home.alt_amsl_m], "spacing_m": args.spacing,
        "unique_ports": args.unique_ports, "port_offset": args.port_offset,
        "signing_key_file": os.path.abspath(args.signing_key) if args.signing_key else None, "params": params,
        "telemetry": args.telemetry, "lockstep": getattr(args, "lockstep_addr", None),
    } for group in groups]


def run(args: argparse.Namespace) -> int:
    if not 1 <= args.count <= 254:
        return _bad(f"--count: expected 1..254, got {args.count}")
    if not (args.speed_factor > 0 and math.isfinite(args.speed_factor)):
        return _bad(f"--speed-factor: expected a number > 0, got {args.speed_factor}")
    if not args.spacing > 0:
        return _bad(f"--spacing: expected metres > 0, got {args.spacing}")
    try:
        home = Home.parse(args.home) if args.home else DEFAULT_HOME
    except ValueError as exc:
        return _bad(f"--home: expected LAT,LON,ALT ({exc})")
    if args.signing_key:
        try:
            size = os.path.getsize(args.signing_key)
        except OSError as exc:
            return _bad(f"--signing-key {args.signing_key}: cannot read ({exc.strerror})")
        if size != 32:
            return _bad(f"--signing-key {args.signing_key}: expected exactly 32 bytes, got {size}")
    args.lockstep_addr = None
    if args.lockstep:
        try:
            args.lockstep_addr = list(parse_address(args.lockstep))
        except ValueError as exc:
            return _bad(f"--lockstep: {exc}")
    params: dict[str, float] = {}
    for item in args.param:
        name, _, value = item.partition("=")
        if name not in PARAMS_BY_NAME:
            return _bad(f"--param {item}: unknown parameter {name!r}")
        try:
            params[name] = float(value)
        except ValueError:
            return _bad(f"--param {item}: expected NAME=NUMBER")
    return asyncio.run(supervise(worker_configs(args, home, params), args.count))


async def supervise(configs: list[dict], count: int) -> int:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    children = []
    status = 0
    try:
        for cfg in configs:
            proc = await asyncio.create_subprocess_exec(
                sys.executable, "-m", "vehicles.worker", json.dumps(cfg),
                stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE, start_new_session=True)
            children.append(proc)

        async def wait_ready(proc) -> bool:
            line = await proc.stdout.readline()
            return line.startswith(b"ready")

        ready_task = asyncio.ensure_future(asyncio.gather(*(wait_ready(p) for p in children)))
        stop_task = asyncio.ensure_future(stop.wait())
        exits = {asyncio.ensure_future(p.wait()): (p, cfg["instances"]) for p, cfg in zip(children, configs)}
        done, _ = await asyncio.wait([ready_task, stop_task, *exits], return_when=asyncio.FIRST_COMPLETED)
        if ready_task in done and all(ready_task.result()):
            print(f"ready: {count} vehicles", flush=True)
            log.info("ready: %d vehicles in %d processes", count, len(children))
            # after "ready" a vehicle process may die or be killed alone (a lost vehicle, on
            # purpose): say so on stderr and keep the others flying
            pending = set(exits)
            while pending and not stop.is_set():
                done, _ = await asyncio.wait([stop_task, *pending], return_when=asyncio.FIRST_COMPLETED)
                for fut in done & pending:
                    proc, instances = exits[fut]
                    sysids = ",".join(str(i + 1) for i in instances)
                    print(f"swarmgcs vehicles: process for sysid {sysids} exited with status {proc.returncode}",
                          file=sys.stderr)
                pending -= done
            status = 0 if stop.is_set() else 1
        elif not stop.is_set():
            # a child closed its report pipe without "ready": let its exit status arrive
            if not any(e.done() for e in exits):
                await asyncio.wait(list(exits), timeout=STOP_GRACE_S, return_when=asyncio.FIRST_COMPLETED)
            codes = [p.returncode for p in children if p.returncode is not None]
            status = 2 if 2 in codes else 1
            if status != 2:     # a status-2 child has already said why, in one line
                print("swarmgcs vehicles: a vehicle process failed to start; stopping all", file=sys.stderr)
        ready_task.cancel()
    finally:
        await _stop_children(children)
    return status


async def _stop_children(children) -> None:
    for proc in children:
        if proc.returncode is None:
            try:
                proc.send_signal(signal.SIGTERM)
            except ProcessLookupError:
                pass
    for proc in children:
        try:
            await asyncio.wait_for(proc.wait(), STOP_GRACE_S)
        except TimeoutError:
            proc.kill()
            await proc.wait()
