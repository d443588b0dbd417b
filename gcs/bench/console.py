"""``swarmgcs bench console``: loop tick jitter with and without the console, side by side.

For each way of running the loop (``--loop-in thread``: a GcsPort thread in the console's
process; ``--loop-in process``, the default: a ProcessPort child), the loop flies N point vehicles
(``swarmgcs vehicles`` in their own processes) in the swarm; then, on the same fleet, phases of
``seconds`` each: no UI; the console App running headless at its 10 Hz refresh; the console with
deliberately slow frames (each refresh burns ``SLOW_FRAME_S`` of CPU in the UI thread, holding the
GIL); no UI again. The figures are the tick interval's deviation from the period (median, p99,
max of |interval - period|), late ticks (interval > 1.5 period) and the tick compute time.
"""

from __future__ import annotations

import asyncio
import os
import time
from typing import Any

import numpy as np

from gcs.console import make_console
from gcs.console.port import GcsPort
from gcs.console.port_api import PortStatus
from gcs.console.port_config import GcsPortConfig
from gcs.console.proc_port import ProcessPort
from gcs.console.screens.main import ConsoleScreen, ConsoleSettings
from gcs.frames import GeoPoint
from gcs.loop import GcsConfig, LinkConfig
from gcs.loop.runner import LoopConfig
from gcs.loop.vehicles_proc import VehicleSpec
from gcs.types import CouzinParams, Environment, Tuning
from px4_contract import DEFAULT_HOME

__all__ = ["main"]

SLOW_FRAME_S = 0.2
PORT_OFFSET = 13000 + (os.getpid() % 40) * 20  # below the ephemeral range (32768..)


class _KeepOpen:
    """The port, except that quitting the App does not close it (the next phase reuses it)."""

    def __init__(self, port: Any) -> None:
        self._port = port

    def __getattr__(self, name: str) -> Any:
        return getattr(self._port, name)

    async def aclose(self, timeout_s: float = 30.0) -> None:
        return None


def _stats(ticks: list[tuple[int, float, float]], period_s: float) -> dict[str, float]:
    arr = np.array(ticks, dtype=float)
    consecutive = np.diff(arr[:, 0]) == 1
    dev = np.abs(np.diff(arr[:, 1])[consecutive] - period_s)
    late = np.diff(arr[:, 1])[consecutive] > 1.5 * period_s
    return {"ticks": float(len(arr)), "median_ms": float(np.median(dev) * 1e3), "p99_ms": float(np.percentile(dev, 99) * 1e3),
            "max_ms": float(dev.max() * 1e3), "late_pct": float(late.mean() * 100), "compute_ms": float(np.median(arr[:, 2]) * 1e3)}


async def _phase(port: Any, seconds: float, ui: str) -> list[tuple[int, float, float]]:
    port.tick_times = []
    if ui == "none":
        await asyncio.sleep(seconds)  # pacing: the phase lasts this long
    else:
        app = make_console(_KeepOpen(port), ConsoleSettings(auto_quit_s=seconds))  # type: ignore[arg-type]
        if ui == "slow":
            original = ConsoleScreen.show_snapshot

            def slow(self: ConsoleScreen, snap: Any) -> None:
                original(self, snap)
                end = time.perf_counter() + SLOW_FRAME_S
                while time.perf_counter() < end:  # CPU-bound: holds the GIL like a slow render
                    pass
            ConsoleScreen.show_snapshot = slow  # type: ignore[method-assign]
        try:
            await app.run_async(headless=True, size=(160, 50))
        finally:
            if ui == "slow":
                ConsoleScreen.show_snapshot = original  # type: ignore[method-assign]
    ticks, port.tick_times = port.tick_times, None
    return ticks


async def _run(count: int, seconds: float) -> int:
    status = 0
    for kind in ("thread", "process"):
        status = max(status, await _run_one(kind, count, seconds))
    return status


async def _run_one(kind: str, count: int, seconds: float) -> int:
    ref = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m)
    cfg = GcsPortConfig(
        gcs=GcsConfig(link=LinkConfig(host="127.0.0.1", port_offset=PORT_OFFSET), loop=LoopConfig(), reference=ref),
        params=CouzinParams(dr_o=6.0, dr_a=14.0), environment=Environment(ground=True, min_separation_m=1.0),
        tuning=Tuning(0.0, 1.0, 0.5), vehicles=VehicleSpec(count=count, model="point", port_offset=PORT_OFFSET),
        expect_vehicles=count)
    port: Any = GcsPort(cfg) if kind == "thread" else ProcessPort(cfg)
    port.start()
    try:
        await port.wait_ready(120.0)
        for verb, kwargs in (("arm_all", {}), ("takeoff_all", {"alt_m": 5.0}), ("start_swarm", {})):
            result = await port.act(verb, **kwargs)
            if not result.ok:
                print(f"bench console: {result.describe()}")
                return 1
        period = 1.0 / 10.0  # the loop's default rate: 1 / tau_s
        print(f"loop in a {kind}: {count} point vehicles in the swarm, loop at {1 / period:.0f} Hz, {seconds:.0f} s per phase; "
              "|tick interval - period|:")
        print(f"{'phase':<34}{'ticks':>6}{'median ms':>11}{'p99 ms':>9}{'max ms':>9}{'late %':>8}{'compute ms':>12}")
        rows = []
        for name, ui in (("no console", "none"), ("console (10 Hz refresh)", "console"),
                         (f"console, slow frames ({SLOW_FRAME_S * 1e3:.0f} ms CPU)", "slow"), ("no console again", "none")):
            s = _stats(await _phase(port, seconds, ui), period)
            rows.append(s)
            print(f"{name:<34}{s['ticks']:>6.0f}{s['median_ms']:>11.2f}{s['p99_ms']:>9.2f}{s['max_ms']:>9.2f}"
                  f"{s['late_pct']:>8.1f}{s['compute_ms']:>12.2f}")
        base = (rows[0]["p99_ms"] + rows[3]["p99_ms"]) / 2
        print(f"p99 ratio console / no console: {rows[1]['p99_ms'] / base:.2f}; slow frames / no console: "
              f"{rows[2]['p99_ms'] / base:.2f}")
        return 0
    finally:
        await port.aclose(60.0)
        if port.status not in (PortStatus.CLOSED,):
            print(f"bench console: port ended {port.status} {port.status_detail}")


def main(quick: bool = False) -> int:
    return asyncio.run(_run(count=6 if quick else 16, seconds=8.0 if quick else 30.0))
