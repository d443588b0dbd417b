"""Lockstep: the GCS's clock and the vehicle processes advance together (gcs/loop/lockstep.py).

Everything here is asserted on simulated time: the point of lockstep is that rates and tick
times are exact whatever the load on the machine, so the tests can say so exactly."""

from __future__ import annotations

import asyncio
import math
import socket

import numpy as np
import pytest

from gcs.clock import ManualClock, RealClock, clock_timeout
from gcs.frames import GeoPoint
from gcs.link import LinkConfig
from gcs.loop import Gcs, GcsConfig
from gcs.loop.lockstep import LockstepClock
from gcs.types import CouzinParams, Environment, Tuning
from px4_contract import DEFAULT_HOME
from px4_contract.lockstep import Kind, decode, encode, parse_address
from vehicles.fleet import Fleet as VehicleFleet
from vehicles.fleet import FleetConfig

REF = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m)


def test_wire_format_round_trip_and_rejects() -> None:
    data = encode(Kind.DONE, 7, 1234, 1.5, 1.52)
    assert decode(data) == (Kind.DONE, 7, 1234, 1.5, 1.52)
    assert decode(data[:-1]) is None
    assert decode(b"XXXX" + data[4:]) is None
    assert decode(data[:4] + bytes([9]) + data[5:]) is None
    assert parse_address("127.0.0.1:4560") == ("127.0.0.1", 4560)
    assert parse_address("4561") == ("127.0.0.1", 4561)
    for bad in ("host:port", "1:0", "1:70000"):
        try:
            parse_address(bad)
        except ValueError:
            continue
        raise AssertionError(f"{bad!r} accepted")


class _ScriptedMember:
    """A vehicle process played by hand on the lockstep link."""

    def __init__(self, clock_addr: tuple[str, int]) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.clock_addr = clock_addr

    def send(self, kind: Kind, seq: int, a: float, b: float) -> None:
        self.sock.sendto(encode(kind, seq, 1, a, b), self.clock_addr)

    async def grant(self, timeout_s: float = 2.0) -> tuple:
        async with asyncio.timeout(timeout_s):
            while True:
                try:
                    msg = decode(self.sock.recv(64))
                except BlockingIOError:
                    await asyncio.sleep(0.001)
                    continue
                if msg is not None and msg[0] == Kind.GRANT:
                    return msg


async def test_clock_waits_for_a_member_and_drops_one_that_stops_answering() -> None:
    async with LockstepClock(1000.0, wait_wall_s=0.3) as clock:
        member = _ScriptedMember(clock.address)
        member.send(Kind.HELLO, 0, 0.0, 0.02)
        _, seq, _, now_s, until_s = await member.grant()
        assert until_s > now_s >= 0.0
        # not answered yet: the clock stays where it was, however long the wall clock runs
        await asyncio.sleep(0.1)
        assert clock.now() <= now_s + 1e-9
        member.send(Kind.DONE, seq, until_s, until_s + 0.02)
        _, seq2, _, now2, until2 = await member.grant()
        assert seq2 == seq + 1 and now2 >= until_s - 1e-9
        # stop answering: dropped after wait_wall_s, and time goes on without it (no hang)
        async with asyncio.timeout(3.0):
            while clock.dropped == 0:
                await asyncio.sleep(0.02)
        t_dropped = clock.now()
        async with asyncio.timeout(3.0):
            await clock.sleep(1.0)
        assert clock.now() >= t_dropped + 1.0 and not clock.members
        # answering again (late) puts it back in the barrier
        member.send(Kind.DONE, seq2, until2, clock.now() - 1.0)
        await member.grant()
        assert len(clock.members) == 1


async def test_clock_never_runs_faster_than_its_speed_factor() -> None:
    async with LockstepClock(10.0) as clock:
        loop = asyncio.get_running_loop()
        wall0 = loop.time()
        await clock.sleep(1.0)
        assert loop.time() - wall0 >= 0.09  # 1 s at 10x is at least 0.1 s of wall time (grain 0.01)


async def test_the_clock_says_its_pace_and_waits_on_its_own_time() -> None:
    """Its own semantics, not a unit-test clock's: speed_factor is the ceiling, to_wall_s the least
    wall time a wait takes at it, and a timeout on it is measured on it (no member stalls it here)."""
    clock = LockstepClock(20.0)
    assert clock.speed_factor == 20.0 and clock.to_wall_s(2.0) == pytest.approx(0.1)
    assert not clock.paced_by_wall and ManualClock().to_wall_s(2.0) == 0.0 and RealClock(4.0).paced_by_wall
    async with clock:
        loop = asyncio.get_running_loop()
        never: asyncio.Future[None] = loop.create_future()
        t0, wall0 = clock.now(), loop.time()
        with pytest.raises(TimeoutError, match="within 1.0 s of clock time"):
            await clock_timeout(clock, never, 1.0)
        assert clock.now() - t0 >= 1.0 - 1e-9 and loop.time() - wall0 >= clock.to_wall_s(1.0) - 0.01


@pytest.mark.parametrize("model", ["point", "f450"])
async def test_swarm_in_lockstep_exact_rates_no_late_tick(model: str, port_offset: int) -> None:
    """Two vehicles and the GCS on one clock, asked for 50x: every tick on time (the loop at
    1/tau), the offboard stream reaches each vehicle at 20 Hz of *its* simulated time, and the
    two clocks agree to one physics step. The JSBSim F450 as well as the point mass."""
    async with LockstepClock(50.0) as clock:
        offset = port_offset
        vcfg = FleetConfig(count=2, model=model, speed_factor=50.0, port_offset=offset, bind_host="127.0.0.1",
                           lockstep=clock.address)
        gcfg = GcsConfig(link=LinkConfig(host="127.0.0.1", port_offset=offset), reference=REF)
        env = Environment(ground=True, ceiling_d_m=-40.0, min_separation_m=1.0)
        async with VehicleFleet(vcfg) as vehicles, Gcs.open(gcfg, params=CouzinParams(), environment=env,
                                                            tuning=Tuning(0.0, 1.0, 0.5), clock=clock) as gcs:
            await vehicles.wait_ready(timeout_s=10.0)
            assert await gcs.wait_for_vehicles(2, timeout_s=20.0) == [1, 2]
            for verb in (gcs.arm_all, lambda: gcs.takeoff_all(5.0, separation_m=1.0), gcs.start_swarm):
                r = await verb()
                assert r.ok, r.describe()
            received: dict[int, list[float]] = {1: [], 2: []}
            for v in vehicles.vehicles:
                on_setpoint = v.commander.on_setpoint

                def spy(sp, t, on_setpoint=on_setpoint, times=received[v.sysid]):
                    times.append(t)
                    on_setpoint(sp, t)
                v.commander.on_setpoint = spy
            late0 = gcs.loop.late_ticks
            tick0 = gcs.snapshot().tick
            await gcs.clock.sleep(5.0)
            assert gcs.loop.late_ticks - late0 == 0
            assert abs((gcs.snapshot().tick - tick0) - 5.0 * gcs.loop.rate_hz) <= 1  # every tick, for 5 s
            offset_s = vehicles._lockstep.offset_s
            assert vehicles._lockstep.attached and vehicles._lockstep.detaches == 0
            assert -vehicles.dt - 1e-9 <= (vehicles.sim_t - offset_s) - clock.now() <= vehicles.dt + 1e-9
            for sysid, times in received.items():
                t = np.array(times)
                assert len(t) > 90, (sysid, len(t))
                # distinct setpoint instants: the vehicles see them on their 50 Hz step grid
                instants = np.unique(np.round(t, 6))
                gaps = np.diff(instants)
                assert gaps.max() <= 0.06 + 1e-6, (sysid, gaps.max())  # never a tick missed
                rate = (len(instants) - 1) / (instants[-1] - instants[0])
                assert math.isclose(rate, 20.0, rel_tol=0.03), (sysid, rate)
            r = await gcs.land_all(wait=True, timeout_s=60.0)
            assert r.ok, r.describe()
    assert clock.dropped == 0


async def test_vehicles_fall_back_to_their_own_clock_when_the_clock_goes_quiet(monkeypatch, port_offset: int) -> None:
    import vehicles.fleet as fleet_module

    monkeypatch.setattr(fleet_module, "VEHICLE_WAIT_WALL_S", 0.3)
    clock = LockstepClock(20.0)
    await clock.start()
    vcfg = FleetConfig(count=1, model="point", speed_factor=20.0, port_offset=port_offset, bind_host="127.0.0.1",
                       lockstep=clock.address)
    async with VehicleFleet(vcfg) as vehicles:
        await vehicles.wait_ready(timeout_s=10.0)
        async with asyncio.timeout(5.0):
            while not vehicles._lockstep.attached:
                await asyncio.sleep(0.01)
        await clock.close()          # the GCS is gone
        async with asyncio.timeout(5.0):
            while vehicles._lockstep.attached:
                await asyncio.sleep(0.02)
        t0 = vehicles.sim_t
        async with asyncio.timeout(5.0):     # its own clock moves it on
            while vehicles.sim_t - t0 < 1.0:
                await asyncio.sleep(0.02)
        assert vehicles._lockstep.detaches == 1
