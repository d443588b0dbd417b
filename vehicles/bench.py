"""``swarmgcs bench vehicles``: real-time factors and CPU per vehicle.

1. In one process, no network: 1 and 16 F450, 256 point-mass (physics + controller + commander).
2. In one process with the MAVLink surface live: 16 F450 streaming telemetry to a listening
   client (sockets, encoding, heartbeats), run flat out.
3. 16 F450 as 16 OS processes (the launcher's default) at real time, a client listening:
   CPU used, in cores, total and per vehicle; the same for 254 point-mass vehicles packed
   into 16 processes (sysids end at 254, so 256 only runs without sockets, in 1.).
Prints medians over repetitions; ``--quick`` does one short repetition.
"""

from __future__ import annotations

import asyncio
import math
import os
import signal
import statistics
import subprocess
import sys
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from px4_contract import sitl_ports
from vehicles.fleet import Fleet, FleetConfig

BENCH_PORT_OFFSET = 9000      # + 0 / 1000 / 2000, all below the ephemeral port range
TICKS = os.sysconf("SC_CLK_TCK")


def _airborne(fleet: Fleet) -> None:
    for v in fleet.vehicles:
        c = v.commander
        c.arm(fleet.sim_t, v.pos().copy(), v.yaw())
        c.takeoff(math.nan, v.pos().copy(), v.yaw(), fleet.sim_t)
    fleet.advance(3.0, telemetry=False)


def rtf_in_process(model: str, count: int, sim_s: float) -> tuple[float, float]:
    """(wall-clock RTF, CPU RTF): simulated seconds per wall second and per CPU second of this
    process; the second is what the code can do when it has a core to itself."""
    fleet = Fleet(FleetConfig(count=count, model=model))
    _airborne(fleet)
    t0, c0 = time.perf_counter(), time.process_time()
    fleet.advance(sim_s, telemetry=False)
    return sim_s / (time.perf_counter() - t0), sim_s / (time.process_time() - c0)


class _NullTransport:
    """Stands in for a socket: counts what would be sent."""

    def __init__(self) -> None:
        self.sent = 0

    def sendto(self, data, addr=None) -> None:
        self.sent += 1


def breakdown(count: int = 16, sim_s: float = 10.0) -> list[tuple[str, float]]:
    """CPU seconds per simulated second of each part of a flying F450 fleet's outer period,
    measured part by part on the same fleet: [(part, CPU s per sim s)]. Telemetry at the default
    (lean) rates on both links, with a listener on each; setpoints received at 20 Hz each."""
    from vehicles._kernels import control_step, yaw_command
    from vehicles.link import MavLink

    fleet = Fleet(FleetConfig(count=count, model="f450"))
    _airborne(fleet)
    b, dt, steps = fleet.backend, fleet.dt, int(round(sim_s / fleet.dt))
    physics_per_step = int(round(dt / b.physics_dt))
    s = b.state
    parts: dict[str, float] = {}

    def timed(name: str, fn) -> None:
        c0 = time.process_time()
        for _ in range(steps):
            fn()
        parts[name] = (time.process_time() - c0) / sim_s

    def jsbsim_runs() -> None:
        for fdm in b.fdms:
            for _ in range(physics_per_step):
                fdm.run()

    def property_writes() -> None:
        for nodes in b._in:
            for node in nodes:
                node.set_double_value(0.0)

    def commander() -> None:
        for slot, v in enumerate(fleet.vehicles):
            v.commander.update(fleet.sim_t, s.pos_ned[slot], s.vel_ned[slot], float(s.att_rad[slot, 2]),
                               float(s.agl_m[slot]), fleet.home_alt_amsl(slot))

    n = fleet.n
    pos_sp, vel_ff = np.full((n, 3), np.nan), np.zeros((n, 3))
    yaw_sp, yawrate, z_up, flying = np.zeros(n), np.full(n, np.nan), np.full(n, np.inf), np.ones(n, dtype=bool)
    out = [np.zeros(n) for _ in range(3)]

    def kernels() -> None:
        yaw_command(fleet.yaw_cmd, yaw_sp, yawrate, s.att_rad[:, 2], flying, dt)
        control_step(s.pos_ned, s.vel_ned, pos_sp, vel_ff, z_up, flying, fleet.yaw_cmd, fleet.gains.matrix,
                     fleet.ctl.vel_int, fleet.ctl.vel_prev, fleet.ctl.vel_dot, dt, fleet.last_vel_sp, *out)

    timed("JSBSim run() (C++: rigid body, motors, our FCS inner loops)", jsbsim_runs)
    timed("JSBSim property writes (6 per vehicle)", property_writes)
    timed("JSBSim property reads + state arrays", b._read)
    timed("commander (modes, failsafes; Python, per vehicle)", commander)
    timed("outer controller (numba kernels)", kernels)
    null = _NullTransport()
    for v in fleet.vehicles:
        for name in ("api", "gcs"):
            link = MavLink(name, v.sysid, ("127.0.0.1", 9), v.handle, fleet.counters[v.slot])
            link.transport, link.partner = null, ("127.0.0.1", 9)
            setattr(v, name, link)
    clock = [fleet.sim_t]

    def telemetry() -> None:
        clock[0] += dt
        for v in fleet.vehicles:
            v.send_due(clock[0])

    timed("telemetry: build + pack (pymavlink), lean rates, 2 links", telemetry)
    enc = mavlink.MAVLink(None, 255, 190)
    frames = [mavlink.MAVLink_set_position_target_local_ned_message(
        0, v.sysid, 1, 1, 0b0000_1111_1100_0111, 0, 0, 0, 1.0, 0.5, 0, 0, 0, 0, 0.3, 0).pack(enc)
        for v in fleet.vehicles]
    k = [0]

    def setpoints() -> None:        # 20 Hz each, on the 50 Hz outer grid
        k[0] += 1
        if int(k[0] * dt * 20.0) != int((k[0] - 1) * dt * 20.0):
            for v, frame in zip(fleet.vehicles, frames):
                v.api.datagram_received(frame, ("127.0.0.1", 9))

    timed("setpoints received: parse + check + commander (20 Hz)", setpoints)
    parts_list = list(parts.items())
    parts_list.append(("telemetry messages per simulated second", null.sent / sim_s))
    b.close()
    return parts_list


class _Listener(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.received = 0
        self.transport = None

    def connection_made(self, transport) -> None:
        self.transport = transport

    def datagram_received(self, data, addr) -> None:
        self.received += 1


async def _listen(count: int, offset: int, unique: bool = False) -> list[_Listener]:
    """Bind the remote ports the vehicles send to and greet every vehicle with a GCS heartbeat."""
    loop = asyncio.get_running_loop()
    remotes = sorted({sitl_ports(i, unique_ports=unique, offset=offset).api_remote for i in range(count)}
                     | {sitl_ports(0, offset=offset).gcs_remote})
    listeners = []
    for port in remotes:
        listener = _Listener()
        await loop.create_datagram_endpoint(lambda listener=listener: listener, local_addr=("127.0.0.1", port))
        listeners.append(listener)
    return listeners


def _greet(listeners, count: int, offset: int) -> None:
    mav = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
    hb = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(mav)
    by_port = {l.transport.get_extra_info("sockname")[1]: l for l in listeners}
    for i in range(count):
        p = sitl_ports(i, offset=offset)
        by_port[p.api_remote].transport.sendto(hb, ("127.0.0.1", p.api_local))
        by_port[p.gcs_remote].transport.sendto(hb, ("127.0.0.1", p.gcs_local))


def rtf_with_mavlink(count: int, wall_s: float) -> tuple[float, float]:
    async def body():
        listeners = await _listen(count, BENCH_PORT_OFFSET)
        cfg = FleetConfig(count=count, model="f450", speed_factor=1000.0, port_offset=BENCH_PORT_OFFSET)
        async with Fleet(cfg) as fleet:
            await fleet.wait_ready(30.0)
            _greet(listeners, count, BENCH_PORT_OFFSET)
            t0, s0, c0 = time.perf_counter(), fleet.sim_t, time.process_time()
            sent = lambda: sum(link.sent for v in fleet.vehicles for link in v.links())  # noqa: E731
            m0 = sent()
            await asyncio.sleep(wall_s)      # measuring over a wall interval
            dt = time.perf_counter() - t0
            msgs = sent() - m0
            rtf = (fleet.sim_t - s0) / dt
            cpu_rtf = (fleet.sim_t - s0) / (time.process_time() - c0)
        for l in listeners:
            l.transport.close()
        return rtf, cpu_rtf, msgs / dt
    return asyncio.run(body())


def _cpu_s(pids: list[int]) -> float:
    total = 0
    for pid in pids:
        try:
            fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
            total += int(fields[11]) + int(fields[12])
        except OSError:
            pass
    return total / TICKS


def _worker_pids(marker: str) -> list[int]:
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                cmd = open(f"/proc/{entry}/cmdline", "rb").read()
            except OSError:
                continue
            if b"vehicles.worker" in cmd and marker.encode() in cmd:
                pids.append(int(entry))
    return pids


def cpu_separate_processes(count: int, wall_s: float, model: str = "f450",
                           processes: int | None = None) -> tuple[float, float]:
    offset = BENCH_PORT_OFFSET + (1000 if model == "f450" else 2000)
    extra = ["--processes", str(processes)] if processes else []
    proc = subprocess.Popen([sys.executable, "-m", "vehicles", "--count", str(count), "--model", model,
                             "--port-offset", str(offset), *extra], stdout=subprocess.PIPE, text=True)
    try:
        if not proc.stdout.readline().startswith("ready:"):
            raise RuntimeError(f"swarmgcs vehicles did not get ready (ports from offset {offset} in use?)")
        pids = _worker_pids(f'"port_offset": {offset}')

        async def body():
            listeners = await _listen(count, offset)
            _greet(listeners, count, offset)
            await asyncio.sleep(1.0)          # let the streams start before measuring
            c0, t0 = _cpu_s(pids), time.perf_counter()
            await asyncio.sleep(wall_s)
            used = (_cpu_s(pids) - c0) / (time.perf_counter() - t0)
            for l in listeners:
                l.transport.close()
            return used
        cores = asyncio.run(body())
        return cores, cores / count
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=20)


def main(quick: bool = False) -> int:
    reps = 1 if quick else 3
    sim_s = 4.0 if quick else 10.0
    print("16 f450 flying, CPU seconds per simulated second, part by part (no sockets):")
    rows = breakdown(16, sim_s)
    total = sum(v for name, v in rows if "per simulated second" not in name)
    for name, value in rows:
        if "per simulated second" in name:
            print(f"  {name}: {value:.0f}")
        else:
            print(f"  {name:62s} {value:7.4f}  ({value / total:5.1%})")
    print(f"  {'sum':62s} {total:7.4f}  (one core: {1 / total:.0f}x real time for these parts alone)")
    print("in one process, no network (physics 250 Hz, control 50 Hz):")
    for model, count in (("f450", 1), ("f450", 16), ("point", 1), ("point", 256)):
        runs = [rtf_in_process(model, count, sim_s if model == "f450" else sim_s / 2) for _ in range(reps)]
        wall = statistics.median(r[0] for r in runs)
        cpu = statistics.median(r[1] for r in runs)
        target = "  (target >= 10)" if (model, count) == ("f450", 16) else ""
        print(f"  {model:5s} x{count:3d}: real-time factor {wall:7.1f} wall-clock, {cpu:7.1f} per CPU-second{target}")
    rtf, cpu_rtf, rate = rtf_with_mavlink(16, 3.0 if quick else 6.0)
    print(f"in one process with MAVLink telemetry to a listener: f450 x16: real-time factor {rtf:.1f} wall-clock, "
          f"{cpu_rtf:.1f} per CPU-second ({rate:.0f} messages sent/s)")
    print(f"(load average now {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores: wall-clock figures drop when "
          f"the machine is shared)")
    status = 0
    try:
        cores, per = cpu_separate_processes(16, 4.0 if quick else 10.0)
        print(f"16 f450 as 16 processes at real time: {cores:.3f} cores in total, {per * 100:.2f} % of a core "
              f"per vehicle  (target < 1 core)")
    except RuntimeError as exc:
        print(f"16 f450 as 16 processes: {exc}")
        status = 1
    n_point, n_proc = (64, 4) if quick else (254, 16)
    try:
        cores, per = cpu_separate_processes(n_point, 4.0 if quick else 10.0, model="point", processes=n_proc)
        print(f"{n_point} point in {n_proc} processes at real time: {cores:.3f} cores in total, "
              f"{per * 100:.2f} % of a core per vehicle")
    except RuntimeError as exc:
        print(f"{n_point} point in {n_proc} processes: {exc}")
        status = 1
    return status


if __name__ == "__main__":
    raise SystemExit(main(quick="--quick" in sys.argv))
