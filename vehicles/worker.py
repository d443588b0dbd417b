"""One vehicle process of the launcher: hosts some instances of the fleet, reports readiness.

Started by ``vehicles.launcher`` as ``python -m vehicles.worker JSON``. Writes one line
``ready <instances>`` on its stdout once every hosted vehicle sends heartbeats (JSBSim's own
console output is sent to /dev/null), stops cleanly on SIGTERM/SIGINT, and stops when its
stdin closes, so it cannot outlive the launcher.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import signal
import sys

from px4_contract import Home
from vehicles.fleet import Fleet, FleetConfig

log = logging.getLogger("vehicles.worker")  # run as __main__


def config_from_json(text: str) -> FleetConfig:
    d = json.loads(text)
    key = None
    if d.get("signing_key_file"):
        with open(d["signing_key_file"], "rb") as fh:
            key = fh.read()
    return FleetConfig(
        count=d["count"], model=d["model"], instances=tuple(d["instances"]), speed_factor=d["speed_factor"],
        home=Home(*d["home"]), spacing_m=d["spacing_m"], unique_ports=d["unique_ports"],
        port_offset=d["port_offset"], signing_key=key, param_overrides=d.get("params", {}),
        telemetry=d.get("telemetry", "lean"), lockstep=tuple(d["lockstep"]) if d.get("lockstep") else None)


async def main_async(config: FleetConfig, report) -> int:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    reader = asyncio.StreamReader()
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin)

    async def watch_parent() -> None:
        await reader.read()          # EOF when the launcher is gone
        stop.set()

    watcher = asyncio.create_task(watch_parent())
    async with Fleet(config) as fleet:
        await fleet.wait_ready(timeout_s=60.0)
        report.write("ready " + ",".join(str(i) for i in fleet.instances) + "\n")
        report.flush()
        log.info("ready: instances %s (%s, port offset %d)", list(fleet.instances), config.model, config.port_offset)
        await stop.wait()
    watcher.cancel()
    return 0


def logging_from_env() -> None:
    """The parent's --log-level on stderr and its run log at info or finer, from the environment
    it exported (SWARMGCS_LOG_LEVEL, SWARMGCS_LOG_FILE; gcs/logs.py, which vehicles/ cannot import)."""
    level = getattr(logging, os.environ.get("SWARMGCS_LOG_LEVEL", "warning").upper(), logging.WARNING)
    fmt = logging.Formatter("%(asctime)s %(levelname)-7s %(processName)s[%(process)d] %(name)s: %(message)s")
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    handlers[0].setLevel(level)
    if os.environ.get("SWARMGCS_LOG_FILE"):
        with contextlib.suppress(OSError):
            handlers.append(logging.FileHandler(os.environ["SWARMGCS_LOG_FILE"], encoding="utf-8"))
            handlers[-1].setLevel(min(level, logging.INFO))
    for h in handlers:
        h.setFormatter(fmt)
    logging.basicConfig(level=min(h.level for h in handlers), handlers=handlers, force=True)
    for name in ("asyncio", "numba"):
        logging.getLogger(name).setLevel(logging.WARNING)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    logging_from_env()
    config = config_from_json(args[0])
    report = os.fdopen(os.dup(1), "w")
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)     # JSBSim prints banners on stdout; keep the report channel clean
    sys.stdout = open(os.devnull, "w")   # nothing but the report reaches the launcher's stdout
    try:
        return asyncio.run(main_async(config, report))
    except OSError as exc:      # a port in use: one line, exit 2
        print(f"swarmgcs vehicles: {exc.strerror}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
