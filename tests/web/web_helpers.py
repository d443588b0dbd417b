"""Small helpers shared by the web tests."""

from __future__ import annotations

import asyncio
import json
import shutil
import tempfile
import threading
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any

import aiohttp
import numpy as np

from gcs.frames import GeoPoint
from gcs.loop import Gcs, GcsConfig, LinkConfig, LoopConfig
from gcs.loop.lockstep import LockstepClock
from gcs.loop.vehicles_proc import VehiclesProcess, VehicleSpec
from gcs.types import CouzinParams, Environment, Tuning, Wall
from gcs.web.server import WebServerHandle, start_web
from px4_contract import DEFAULT_HOME
from vr_input import make_source
from vr_input.webxr import WebXRSource

N_VEHICLES = 16
SPEED_FACTOR = 1.0  # real time at most: the most slack for a busy machine's scheduling
ENV = Environment(ground=True, ceiling_d_m=-40.0, min_separation_m=0.5, walls=(Wall(north_m=80.0, thickness_m=4.0,
                  gap_east_min_m=16.0, gap_east_max_m=24.0),),
                  geofence_min_ned=np.array([-60.0, -60.0, -40.0]), geofence_max_ned=np.array([140.0, 60.0, 0.0]))
WEBXR_CFG = {"kind": "webxr", "scale": 10.0, "anchor": "fixed", "anchor_ned": [0.0, 0.0, -10.0],
             "fade_in_s": 0.2, "fade_out_s": 0.4, "stale_s": 0.5}


class Stack:
    """The background loop and what runs on it."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, name="web-test-stack", daemon=True)
        self.thread.start()
        self.gcs: Gcs | None = None
        self.web: WebServerHandle | None = None
        self.source: WebXRSource | None = None
        self.vehicles: VehiclesProcess | None = None
        self.clock: LockstepClock | None = None
        self.tmp = Path(tempfile.mkdtemp(prefix="swarmgcs-web-test-"))

    def call(self, make: Callable[[], Coroutine[Any, Any, Any]], timeout_s: float) -> Any:
        return asyncio.run_coroutine_threadsafe(make(), self.loop).result(timeout_s)

    async def up(self, offset: int) -> None:
        self.source = make_source(WEBXR_CFG, environment=ENV, seed=0)  # type: ignore[assignment]
        ref = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m)
        config = GcsConfig(link=LinkConfig(host="127.0.0.1", port_offset=offset), loop=LoopConfig(seed=0),
                           reference=ref, speed_factor=SPEED_FACTOR)
        # the loop and the vehicles step on one lockstep clock (SPEED_FACTOR its ceiling): a busy
        # 2-core machine (Chromium rendering WebGL in software beside us) slows the flight instead
        # of starving it. On the wall clock a starved loop put 0.41 s between two ticks (the XR
        # fade test) and its vehicles left OFFBOARD (run 26 of docs/reliability.md). The page's
        # input still arrives on wall time, and the source dates it so (vr_input/webxr.py)
        self.clock = LockstepClock(SPEED_FACTOR)
        await self.clock.start()
        self.gcs = Gcs.open(config, params=CouzinParams(dr_o=6.0, dr_a=14.0), environment=ENV,
                            tuning=Tuning(2.0, 1.0, 0.5), source=self.source, clock=self.clock)
        await self.gcs.start()
        self.web = await start_web(self.gcs, "127.0.0.1", 0, environment=ENV)
        # the vehicles wait 5 s, not PX4's 1 s, before leaving OFFBOARD (slack kept from before lockstep)
        self.vehicles = VehiclesProcess(VehicleSpec(count=N_VEHICLES, model="point", speed_factor=SPEED_FACTOR,
                                                    port_offset=offset, params=(("COM_OF_LOSS_T", 5.0),),
                                                    lockstep=self.clock.address),
                                        stderr_path=self.tmp / "vehicles.stderr")
        await self.vehicles.start()
        await self.gcs.wait_for_vehicles(N_VEHICLES, timeout_s=60.0)
        for verb in (self.gcs.arm_all, lambda: self.gcs.takeoff_all(6.0, timeout_s=60.0), self.gcs.start_swarm):
            result = await verb()
            assert result.ok, f"{result.describe()}; vehicles' stderr: {self.vehicles._stderr_tail()}"
        # the vehicles' processes fly on their own clocks until their HELLO is answered, then step on
        # this one (by now: arm, take-off and OFFBOARD took seconds of it)
        assert self.clock.members, "the vehicles do not step on the stack's lockstep clock"

    async def ensure_swarm(self, min_members: int = N_VEHICLES // 2, timeout_s: float = 30.0) -> int:
        """Bring vehicles that left the swarm (held after an offboard loss) back into it; bounded."""
        snap = self.gcs.snapshot()
        if snap is None or int(snap.members.sum()) < min_members:
            await self.gcs.start_swarm()
        async with asyncio.timeout(timeout_s):
            async for snap in self.gcs.snapshots():
                if int(snap.members.sum()) >= min_members:
                    return int(snap.members.sum())
        raise AssertionError("the loop stopped")

    def swarm(self, min_members: int = N_VEHICLES // 2) -> int:
        return self.call(lambda: self.ensure_swarm(min_members), 40.0)

    async def down(self) -> None:
        try:
            await stop_all(self.web, self.gcs, self.vehicles)
        finally:
            if self.clock is not None:
                await self.clock.close()

    def close(self) -> None:
        try:
            self.call(self.down, 60.0)
        finally:
            self.loop.call_soon_threadsafe(self.loop.stop)
            self.thread.join(10.0)
            shutil.rmtree(self.tmp, ignore_errors=True)


async def stop_all(web: Any, gcs: Any, vehicles: Any) -> None:
    """The server, then the loop, then the vehicles (each that was started)."""
    if web is not None:
        await web.close()
    if gcs is not None:
        await gcs.close()
    if vehicles is not None:
        await vehicles.stop()


async def wait_until(predicate: Callable[[], Any], timeout_s: float, what: str, poll_s: float = 0.02) -> Any:
    """Poll ``predicate`` until it returns something truthy, at most ``timeout_s`` (a bounded wait)."""
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if loop.time() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        await asyncio.sleep(poll_s)


async def next_of(ws: aiohttp.ClientWebSocketResponse, kind: str, timeout_s: float = 5.0) -> dict[str, Any]:
    """The next message of type ``kind`` (frames in between are skipped), bounded."""
    async with asyncio.timeout(timeout_s):
        while True:
            msg = await ws.receive()
            if msg.type != aiohttp.WSMsgType.TEXT:
                raise AssertionError(f"connection ended while waiting for {kind!r}: {msg.type!r} {msg.data!r}")
            body = json.loads(msg.data)
            if body.get("type") == kind:
                return body


class Hand:
    """What the page would send each XR frame for the right controller (left absent)."""

    def __init__(self) -> None:
        self.pos = [0.0, 1.1, -0.4]  # the webxr kind's default rest point
        self.trigger = 1.0
        self.tracked = True
        self.sending = True

    def message(self, t_ms: float) -> str:
        right = {"pos": self.pos, "quat": [0.0, 0.0, 0.0, 1.0], "vel": [0.0, 0.0, 0.0], "tracked": self.tracked,
                 "trigger": self.trigger, "squeeze": 0.0}
        return json.dumps({"type": "xr", "t_ms": t_ms, "hands": {"left": None, "right": right}})


async def stream(ws: aiohttp.ClientWebSocketResponse, hand: Hand) -> None:
    loop = asyncio.get_running_loop()
    while True:
        if hand.sending:
            await ws.send_str(hand.message(loop.time() * 1000))
        await asyncio.sleep(1 / 60)  # a 60 Hz producer, like a headset's frame loop
