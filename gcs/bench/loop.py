"""``swarmgcs bench loop``: what one GCS process costs per tick for 16, 64 and 254 vehicles.

The vehicles (point-mass model) run in another process (``swarmgcs vehicles``); the GCS runs
here, in one asyncio loop, at the loop rate = offboard rate = 20 Hz of real time. After arming,
take-off and OFFBOARD the swarm flies for a while and we print:

* tick share: wall time of one tick (fleet snapshot, Couzin, influence, safety, handing the
  setpoints to the socket) over the period, median and p99;
* GCS CPU share: the process's CPU time over wall time while flying (adds receiving telemetry,
  the offboard re-send timer, heartbeats);
* setpoint rate achieved per vehicle versus the target;
* latency from sampling the controller pair to each vehicle's setpoint leaving the socket,
  median and p99 over all vehicles and ticks.

Target: 256 vehicles at 20 Hz using < 25 % of the period; we measure 254, the most one MAVLink
network can address (sysids 1..254; 255 is the ground station's, QGroundControl's by convention).
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import os
import socket
import time
from collections.abc import Iterator

import numpy as np

from gcs.frames import GeoPoint
from gcs.link import LinkConfig
from gcs.bench.pymavlink_ref import DatagramSample, reference_cost
from gcs.link.enums import MsgId
from gcs.link.transport import DatagramHandler, Endpoint, PortRole, open_udp_endpoint
from gcs.loop.api import Gcs, GcsConfig
from gcs.loop.runner import LoopConfig
from gcs.loop.vehicles_proc import VehicleSpec, VehiclesProcess
from gcs.types import (
    ControllerPair,
    ControllerPose,
    CouzinParams,
    Environment,
    SwarmView,
    Tuning,
    idle_pose,
)
from px4_contract import DEFAULT_HOME
from px4_contract.port_blocks import BLOCK_VEHICLES, acquire_port_block, block_ports

__all__ = ["main"]

RATE_HZ = 20.0
REF = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m)


class _PlaneOperator:
    """A controller source that costs nothing: one engaged hand, a plane north of the swarm."""

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        c = view.centroid_ned
        hand = ControllerPose(c + np.array([20.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.zeros(3), True, True, t_s)
        return ControllerPair(hand, idle_pose(t_s))

    def close(self) -> None:
        pass


async def _measure(n: int, fly_s: float, offset: int) -> dict[str, float]:
    sample = DatagramSample()

    async def sampled_endpoint(host: str, port: int, role: PortRole, handler: DatagramHandler) -> Endpoint:
        return await open_udp_endpoint(host, port, role, sample.wrap(handler))

    spec = VehicleSpec(count=n, model="point", speed_factor=1.0, home=(REF.lat_deg, REF.lon_deg, REF.alt_m),
                       spacing_m=5.0, port_offset=offset, processes=1 if n <= 64 else 2)
    # the telemetry the loop needs, and little else (every message costs both processes CPU)
    rates = ((int(MsgId.HEARTBEAT), 4.0), (int(MsgId.LOCAL_POSITION_NED), 10.0), (int(MsgId.ATTITUDE), 2.0),
             (int(MsgId.GLOBAL_POSITION_INT), 2.0))
    # generous command timeouts: hundreds of vehicles in one or two processes answer slowly while
    # they start streaming, and command latency is not what this bench measures
    link = LinkConfig(host="127.0.0.1", port_offset=offset, offboard_rate_hz=RATE_HZ, message_rates_hz=rates,
                      command_timeout_s=1.0, command_attempts=5, lost_after_s=3.0)
    cfg = GcsConfig(link=link, loop=LoopConfig(rate_hz=RATE_HZ), reference=REF)
    params = CouzinParams(tau_s=1.0 / RATE_HZ, speed_m_s=2.0)
    env = Environment(ground=True, min_separation_m=0.5)
    async with VehiclesProcess(spec, ready_timeout_s=120.0):
        gcs = Gcs.open(cfg, params=params, environment=env, tuning=Tuning(0.5, 0.2, 0.1), source=_PlaneOperator(),
                       endpoint_factory=sampled_endpoint)
        async with gcs:
            await gcs.wait_for_vehicles(n, timeout_s=60.0)
            for name, step in (("arm", gcs.arm_all), ("takeoff", lambda: gcs.takeoff_all(4.0, separation_m=0.05)),
                               ("offboard", gcs.start_swarm)):
                result = await step()
                if not result.ok:
                    raise RuntimeError(f"bench loop N={n}: {result.describe()}")
            latencies: list[float] = []
            loop = gcs.loop
            seen: dict[int, float] = {}

            def on_send(sysid: int, perf: float) -> None:
                # the first send of each vehicle after each controller sample (the timer's later
                # re-sends of the same setpoint are not latency)
                stamp = loop.pair_sample_perf
                if math.isfinite(stamp) and seen.get(sysid) != stamp:
                    seen[sysid] = stamp
                    latencies.append(perf - stamp)

            await gcs.clock.sleep(1.0)  # let the swarm settle into its rhythm
            gcs.link.send_hook = on_send
            ticks_from = loop.tick_costs.count
            sent0 = gcs.link.setpoints_sent
            per0 = _sent_per_vehicle(gcs)
            rx0, tx0 = gcs.link.rx_messages, gcs.link.tx_messages
            sample.on = True
            cpu0, wall0 = time.process_time(), time.perf_counter()
            await gcs.clock.sleep(fly_s)
            cpu1, wall1 = time.process_time(), time.perf_counter()
            sample.on = False
            sent1 = gcs.link.setpoints_sent
            per1 = _sent_per_vehicle(gcs)
            rx1, tx1 = gcs.link.rx_messages, gcs.link.tx_messages
            ticks, ticks_cpu = loop.tick_costs.since(ticks_from)
            members = int(gcs.snapshot().members.sum()) if gcs.snapshot() is not None else 0
            await gcs.land_all()
    period = 1.0 / RATE_HZ
    lat = np.array(latencies) if latencies else np.array([math.nan])
    wall = wall1 - wall0
    ref = reference_cost(sample.datagrams, rx1 - rx0, tx1 - tx0)
    min_rate = min((per1.get(s, 0) - per0.get(s, 0)) / wall for s in per1) if per1 else math.nan
    return {
        "n": n, "members": members,
        "tick_share_median": float(np.median(ticks) / period), "tick_share_p99": float(np.quantile(ticks, 0.99) / period),
        "tick_cpu_median": float(np.median(ticks_cpu) / period), "tick_cpu_p99": float(np.quantile(ticks_cpu, 0.99) / period),
        "cpu_share": (cpu1 - cpu0) / wall,
        "setpoint_rate_hz": (sent1 - sent0) / wall / n, "setpoint_rate_min_hz": min_rate,
        "rx_msgs_s": (rx1 - rx0) / wall, "tx_msgs_s": (tx1 - tx0) / wall,
        "pymavlink_share": ref.cpu_s / wall, "pymavlink_parse_share": ref.parse_cpu_s / wall,
        "pymavlink_pack_share": ref.pack_cpu_s / wall,
        "latency_ms_median": float(np.median(lat) * 1e3), "latency_ms_p99": float(np.quantile(lat, 0.99) * 1e3),
    }


@contextlib.contextmanager
def _ports_for(n: int) -> Iterator[int]:
    """A port offset for ``n`` vehicles: a held port block (50 vehicles) when it fits, else the
    first offset above the blocks whose every port binds right now (a bench, not a test: a
    race with another process is possible and reported as a failed size)."""
    if n <= BLOCK_VEHICLES:
        with acquire_port_block() as block:
            yield block.offset
            return
    for offset in range(33000 - 14540, 46000, 700):
        socks = []
        try:
            for port in sorted(block_ports(offset, n)):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(sock)
                sock.bind(("127.0.0.1", port))
        except OSError:
            continue
        finally:
            for sock in socks:
                sock.close()
        yield offset
        return
    raise RuntimeError(f"no free port range for {n} vehicles")


def _sent_per_vehicle(gcs: Gcs) -> dict[int, int]:
    out = {}
    for s in gcs.link.sysids():
        rec = gcs.link.record(s)
        if rec is not None:
            out[s] = rec.setpoints_sent
    return out


def main(quick: bool = False) -> int:
    # 254, not 256: MAVLink sysids run 1..255 and 255 is a ground station's, so one network holds at most 254
    sizes = (16, 64) if quick else (16, 64, 254)
    fly_s = 5.0 if quick else 15.0
    print(f"GCS loop and offboard stream at {RATE_HZ:.0f} Hz, point vehicles in another process, "
          f"{fly_s:.0f} s flying per size")
    print("tick wall: the tick's wall time / period (includes waiting for a core); tick CPU: its CPU time / "
          "period; GCS CPU: the whole process (telemetry, timer) / wall")
    print("pymavlink alone: the CPU pymavlink takes to parse the messages the GCS received (its own datagrams, "
          "replayed) and to pack as many setpoint frames as it sent; ratio: GCS CPU / that")
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    print(f"{'N':>5} {'tick wall med':>14} {'p99':>7} {'tick CPU med':>13} {'p99':>7} {'GCS CPU':>8} "
          f"{'setpoint Hz':>12} {'min':>6} {'target':>7} {'latency ms med':>15} {'p99':>7} {'rx msg/s':>9} "
          f"{'pymavlink alone':>16} {'ratio':>6}")
    status = 0
    for n in sizes:
        try:
            with _ports_for(n) as offset:  # ports nobody else on this machine uses meanwhile
                r = asyncio.run(_measure(n, fly_s, offset))
        except Exception as exc:  # noqa: BLE001 - report and go on with the next size
            print(f"{n:>5} failed: {exc}")
            status = 1
            continue
        ratio = r["cpu_share"] / r["pymavlink_share"] if r["pymavlink_share"] > 0 else math.nan
        print(f"{n:>5} {r['tick_share_median']:>14.1%} {r['tick_share_p99']:>7.1%} {r['tick_cpu_median']:>13.1%} "
              f"{r['tick_cpu_p99']:>7.1%} {r['cpu_share']:>8.1%} "
              f"{r['setpoint_rate_hz']:>12.2f} {r['setpoint_rate_min_hz']:>6.2f} {RATE_HZ:>7.1f} "
              f"{r['latency_ms_median']:>15.2f} {r['latency_ms_p99']:>7.2f} {r['rx_msgs_s']:>9.0f} "
              f"{r['pymavlink_share']:>16.1%} {ratio:>6.1f}")
        if n >= 254 and (r["tick_cpu_p99"] >= 0.20 or r["setpoint_rate_min_hz"] < 19.5):
            print("  (short of the 254-vehicle target: tick CPU p99 < 20 %, every vehicle >= 19.5 Hz)")
        if n == 16 and r["cpu_share"] >= 0.05:
            print("  (short of the 16-vehicle target: GCS under 5 % of a core)")
    print(f"load average at end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return status
