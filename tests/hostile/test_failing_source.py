"""An operator source that raises (a VR driver error, a bad recording) must not take the loop down:
while the loop is dead the link keeps re-sending the last velocity setpoints and the swarm would
fly on blind, straight ahead (finding F9)."""

from __future__ import annotations

import asyncio

from pymavlink.dialects.v20 import common as mavlink
from test_gcs_parser_fuzz import REF, FakeNet, _vehicle_frames

from gcs.link import Link, LinkConfig
from gcs.loop.runner import LoopConfig, SwarmLoop
from gcs.types import CouzinParams, Environment, Tuning


class Exploding:
    def __init__(self) -> None:
        self.calls = 0

    def sample(self, t_s, view):
        self.calls += 1
        raise RuntimeError("tracking driver crashed")

    def close(self) -> None:
        pass


async def test_the_loop_survives_a_source_that_raises() -> None:
    net = FakeNet()
    link = Link(LinkConfig(host="127.0.0.1"), reference=REF, endpoint_factory=net)
    loop = SwarmLoop(link, params=CouzinParams(r_r=1.0, dr_o=1.0, dr_a=14.0, speed_m_s=3.0),
                     environment=Environment(ground=True, min_separation_m=0.5), tuning=Tuning(1.0, 1.0, 0.5),
                     source=Exploding(), config=LoopConfig(rate_hz=20.0))
    await link.start()
    task = asyncio.ensure_future(loop.run())
    try:
        for s in (1, 2):
            mav = mavlink.MAVLink(None, srcSystem=s, srcComponent=1)
            for f in _vehicle_frames(mav):
                net.deliver(14540, f, ("127.0.0.1", 14579 + s))
            assert link.start_stream(s)
        loop.add_to_swarm([1, 2])
        ticks0 = loop._tick
        # the loop must tick on through the failures: wait (bounded; generous for a loaded box,
        # 0.15 s of work at 20 Hz) for three more ticks, or for the loop task to end
        async with asyncio.timeout(30.0):
            while not task.done() and not (loop._tick >= ticks0 + 3 and loop.source.calls >= 3):
                await asyncio.sleep(0.01)
        assert not task.done(), task.exception() if task.done() else None
        snap = loop.snapshot()
        assert snap is not None and snap.members.all(), snap
    finally:
        loop.stop()
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        await link.close()
