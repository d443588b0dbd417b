"""The vehicle engine: N simulated PX4-like vehicles in one process and one asyncio loop.

    config = FleetConfig(count=4, model="point", port_offset=1000)
    async with Fleet(config) as fleet:      # binds sockets, starts the sim task
        await fleet.wait_ready(timeout_s=5) # every vehicle has sent a HEARTBEAT
        ...                                 # talk MAVLink to 14540+offset+i

``Fleet.advance(sim_s)`` steps without the network clock (benchmarks, lockstep tests).
Simulated time runs ``speed_factor`` times faster than the wall clock; every rate and timeout
of the vehicles is in simulated time.
"""

from __future__ import annotations

import asyncio
import math
import socket
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from px4_contract import DEFAULT_HOME, Home, sitl_ports
from vehicles.backend import Backend, MotorState
from vehicles.battery import Battery
from vehicles.commander import Params
from vehicles._kernels import control_step, yaw_command
from vehicles.control import ControlGains, ControlState
from vehicles.geo import EARTH_RADIUS_M
from px4_contract.lockstep import VEHICLE_WAIT_WALL_S
from vehicles.link import DropCounters, MavLink, Verifier
from vehicles.lockstep import LockstepClient
from vehicles.surface import VehicleSurface
from vehicles.world import World

MODELS = ("f450", "point")
BATTERY_EVERY = 5      # battery model at a fifth of the outer-loop rate
BURST_WALL_S = 0.02    # longest run of simulation steps between two looks at the network
MAX_BEHIND_S = 0.5     # simulated seconds the clock may lag before it slips


@dataclass(frozen=True)
class FleetConfig:
    count: int = 1
    model: str = "point"
    instances: tuple[int, ...] | None = None   # which of 0..count-1 this process hosts
    speed_factor: float = 1.0
    home: Home = DEFAULT_HOME
    spacing_m: float = 5.0
    unique_ports: bool = False
    port_offset: int = 0
    signing_key: bytes | None = None
    physics_hz: float = 250.0
    control_hz: float = 50.0
    bind_host: str = "0.0.0.0"
    telemetry: str = "lean"        # "lean" (default rates, cheap at scale) or "px4" (PX4's own rates)
    param_overrides: Mapping[str, float] = field(default_factory=dict)
    lockstep: tuple[str, int] | None = None   # the GCS clock's address: step only as far as it grants

    def __post_init__(self) -> None:
        if self.count < 1 or self.count > 256:   # > 254 only in-process: MAVLink ids end at 254 here
            raise ValueError(f"count must be 1..256, got {self.count}")
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {self.model!r}")
        if not (self.speed_factor > 0 and math.isfinite(self.speed_factor)):
            raise ValueError(f"speed_factor must be > 0, got {self.speed_factor}")
        if self.physics_hz < 250:
            raise ValueError("physics_hz must be >= 250")
        if self.telemetry not in ("lean", "px4"):
            raise ValueError(f"telemetry must be 'lean' or 'px4', got {self.telemetry!r}")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ValueError("signing key must be 32 bytes")

    def hosted(self) -> tuple[int, ...]:
        return tuple(range(self.count)) if self.instances is None else tuple(self.instances)


def grid_origins(count: int, home: Home, spacing_m: float) -> list[tuple[float, float, float]]:
    """Boot points of instances 0..count-1: a square grid centred on ``home``, rows northward."""
    cols = max(1, math.ceil(math.sqrt(count)))
    rows = math.ceil(count / cols)
    out = []
    for i in range(count):
        north = (i // cols - (rows - 1) / 2.0) * spacing_m
        east = (i % cols - (cols - 1) / 2.0) * spacing_m
        lat = home.lat_deg + math.degrees(north / EARTH_RADIUS_M)
        lon = home.lon_deg + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(home.lat_deg))))
        out.append((lat, lon, home.alt_amsl_m))
    return out


def make_backend(model: str, origins, physics_hz: float) -> Backend:
    if model == "f450":
        from vehicles.f450 import F450Backend
        return F450Backend(origins, physics_hz)
    from vehicles.point import PointBackend
    return PointBackend(origins, physics_hz)


class Fleet:
    def __init__(self, config: FleetConfig) -> None:
        self.config = config
        self.instances = config.hosted()
        all_origins = grid_origins(config.count, config.home, config.spacing_m)
        self.backend = make_backend(config.model, [all_origins[i] for i in self.instances], config.physics_hz)
        n = len(self.instances)
        self.n = n
        self.dt = 1.0 / config.control_hz
        self.gains = ControlGains(n)
        self.gains.hover_thrust[:] = self.backend.nominal_hover_thrust
        self.ctl = ControlState(n)
        self.battery = Battery(n)
        self.counters = [DropCounters() for _ in range(n)]
        self.world = World(self.backend.state, self.battery, self.counters)
        self.yaw_cmd = self.backend.state.att_rad[:, 2].copy()
        self.motor = np.zeros(n, dtype=np.int64)
        self._battery_dt = 0.0
        self.last_vel_sp = np.zeros((n, 3))
        self._roll, self._pitch, self._thrust = np.zeros(n), np.zeros(n), np.zeros(n)
        self.vehicles: list[VehicleSurface] = []
        for slot, instance in enumerate(self.instances):
            sysid = instance + 1
            overrides = {"MAV_SYS_ID": sysid, "MPC_THR_HOVER": self.backend.nominal_hover_thrust}
            overrides.update(config.param_overrides)
            params = Params(overrides)
            params.listeners.append(lambda name, value, slot=slot: self._apply_param(slot, name, value))
            for name, value in params.values.items():
                self._apply_param(slot, name, value)
            self.vehicles.append(VehicleSurface(self.world, slot, sysid, params, config.telemetry))
        self._ready = asyncio.Event()
        self._task: asyncio.Task | None = None
        self._lockstep: LockstepClient | None = None
        self._stop = False
        self.steps = 0
        self.slipped_sim_s = 0.0     # simulated time given up because the process could not keep up

    # ---- parameters -> controller -----------------------------------------------------
    def _apply_param(self, slot: int, name: str, value: float) -> None:
        g = self.gains
        table = {"MPC_XY_VEL_MAX": g.xy_vel_max, "MPC_Z_VEL_MAX_UP": g.z_vel_max_up,
                 "MPC_Z_VEL_MAX_DN": g.z_vel_max_dn, "MPC_XY_VEL_P_ACC": g.xy_vel_p,
                 "MPC_XY_VEL_I_ACC": g.xy_vel_i, "MPC_XY_VEL_D_ACC": g.xy_vel_d,
                 "MPC_Z_VEL_P_ACC": g.z_vel_p, "MPC_Z_VEL_I_ACC": g.z_vel_i, "MPC_XY_P": g.xy_p,
                 "MPC_Z_P": g.z_p, "MPC_THR_HOVER": g.hover_thrust}
        if name in table:
            table[name][slot] = value
        elif name == "MPC_TILTMAX_AIR":
            g.tilt_max_rad[slot] = math.radians(value)

    @property
    def sim_t(self) -> float:
        """Simulated seconds since start."""
        return self.world.sim_t

    def home_alt_amsl(self, slot: int) -> float:
        return self.vehicles[slot].home_alt_amsl()

    # ---- one outer-loop period --------------------------------------------------------
    def step(self) -> None:
        dt = self.dt
        s = self.backend.state
        n = self.n
        pos_sp = np.full((n, 3), np.nan)
        vel_ff = np.full((n, 3), np.nan)
        yaw_sp = np.empty(n)
        yawrate = np.full(n, np.nan)
        z_up = np.full(n, np.inf)
        for slot, v in enumerate(self.vehicles):
            out = v.commander.update(self.sim_t, s.pos_ned[slot], s.vel_ned[slot], float(s.att_rad[slot, 2]),
                                     float(s.agl_m[slot]), self.home_alt_amsl(slot))
            self.motor[slot], pos_sp[slot], vel_ff[slot], yaw_sp[slot], yawrate[slot], z_up[slot] = out
        flying = self.motor == MotorState.FLY
        attitude = [(slot, v.commander.attitude_sp) for slot, v in enumerate(self.vehicles)
                    if v.commander.attitude_sp is not None]
        for slot, _ in attitude:  # the velocity loop idles (no error, no integration) under attitude
            vel_ff[slot] = s.vel_ned[slot]
        yaw_command(self.yaw_cmd, yaw_sp, yawrate, s.att_rad[:, 2], flying, dt)
        ctl = self.ctl
        control_step(s.pos_ned, s.vel_ned, pos_sp, vel_ff, z_up, flying, self.yaw_cmd, self.gains.matrix,
                     ctl.vel_int, ctl.vel_prev, ctl.vel_dot, dt, self.last_vel_sp, self._roll, self._pitch,
                     self._thrust)
        for slot, (roll, pitch, thrust) in attitude:  # offboard attitude: PX4 flies the setpoint as given
            ctl.vel_int[slot] = 0.0
            if flying[slot]:
                self._roll[slot], self._pitch[slot], self._thrust[slot] = roll, pitch, thrust
        self.backend.step(dt, self._roll, self._pitch, self.yaw_cmd, self._thrust, self.motor)
        self._battery_dt += dt
        if self.steps % BATTERY_EVERY == 0:
            self.battery.step(self._battery_dt, s.thrust, self.motor != MotorState.OFF)
            self._battery_dt = 0.0
        self.world.sim_t += dt
        self.steps += 1

    def send_telemetry(self) -> None:
        t = self.sim_t
        for v in self.vehicles:
            v.send_due(t)

    def advance(self, sim_s: float, telemetry: bool = True) -> None:
        """Step ``sim_s`` simulated seconds as fast as possible (no network pacing)."""
        for _ in range(max(1, int(round(sim_s / self.dt)))):
            self.step()
            if telemetry:
                self.send_telemetry()

    # ---- network ----------------------------------------------------------------------
    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        cfg = self.config
        for v, instance in zip(self.vehicles, self.instances):
            ports = sitl_ports(instance, unique_ports=cfg.unique_ports, offset=cfg.port_offset)
            verifier = Verifier(cfg.signing_key) if cfg.signing_key else None  # one replay table per vehicle
            v.signing_key = cfg.signing_key
            for name, local, remote in (("api", ports.api_local, ports.api_remote),
                                        ("gcs", ports.gcs_local, ports.gcs_remote)):
                link = MavLink(name, v.sysid, (ports.host, remote), v.handle, self.counters[v.slot],
                               cfg.signing_key, link_id=0 if name == "api" else 1, verifier=verifier)
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                try:
                    sock.setblocking(False)
                    sock.bind((cfg.bind_host, local))
                except OSError as exc:
                    sock.close()
                    await self.stop()
                    raise OSError(exc.errno, f"cannot bind UDP {cfg.bind_host}:{local} for sysid {v.sysid} "
                                             f"({exc.strerror})") from exc
                await loop.create_datagram_endpoint(lambda link=link: link, sock=sock)
                link.sock = sock
                setattr(v, name, link)
        if cfg.lockstep is not None:
            _, self._lockstep = await loop.create_datagram_endpoint(
                lambda: LockstepClient(cfg.lockstep), remote_addr=cfg.lockstep)
        self._task = asyncio.create_task(self._run(), name="vehicles-sim")

    async def _run(self) -> None:
        if self._lockstep is None:
            await self._run_free()
            return
        while not self._stop:          # own clock until the GCS's clock grants, lockstep until it goes quiet
            await self._run_free(until_granted=True)
            await self._run_lockstep()

    async def _run_free(self, until_granted: bool = False) -> None:
        """Step on the scaled wall clock. Bursts of catch-up steps yield to the network at least
        every BURST_WALL_S, so commands are answered promptly even when the process is behind;
        more than MAX_BEHIND_S (simulated) behind, the clock slips instead of spiralling. With
        ``until_granted``, announce this process to the lockstep clock and return on its grant."""
        loop = asyncio.get_running_loop()
        k = self.config.speed_factor
        wall0 = loop.time()
        done_steps = 0
        max_behind = max(4, int(MAX_BEHIND_S / self.dt))
        ls = self._lockstep
        while not self._stop:
            if until_granted and ls is not None:
                if ls.has_grant:
                    return
                ls.hello(self.sim_t, self.dt)
            now = loop.time()
            due = int((now - wall0) * k / self.dt)
            behind = due - done_steps
            if behind > max_behind:        # cannot keep up: slip the clock, don't spiral
                slip = behind - max_behind
                wall0 += slip * self.dt / k
                self.slipped_sim_s += slip * self.dt
                due -= slip
            deadline = now + BURST_WALL_S
            while done_steps < due:
                self.step()
                self.send_telemetry()
                done_steps += 1
                if loop.time() > deadline:
                    break
            self._check_ready()
            next_wall = wall0 + (done_steps + 1) * self.dt / k
            await asyncio.sleep(max(0.0, next_wall - loop.time()))

    async def _run_lockstep(self) -> None:
        """Step only as far as the clock grants, reading every queued datagram before each grant
        (so what the GCS sent before it is in force), and say how far we got. Returns when no
        grant comes for VEHICLE_WAIT_WALL_S: the GCS is gone, we are on our own clock again."""
        ls = self._lockstep
        assert ls is not None
        max_behind = MAX_BEHIND_S
        while not self._stop:
            grant = ls.take_grant()
            if grant is None:
                try:
                    await ls.wait_grant(VEHICLE_WAIT_WALL_S)
                except TimeoutError:
                    ls.detach()
                    return
                continue
            seq, clock_now_s, until_s = grant
            if not ls.attached:
                ls.attach(self.sim_t, clock_now_s, self.dt)
            for v in self.vehicles:
                for link in v.links():
                    link.drain()
            allowed = until_s + ls.offset_s
            if allowed - self.sim_t > max_behind:     # we were left behind (dropped, or stalled)
                slip = allowed - self.sim_t - max_behind
                ls.offset_s -= slip
                self.slipped_sim_s += slip
                allowed -= slip
            while self.sim_t + self.dt <= allowed + 1e-9:
                self.step()
                self.send_telemetry()
            ls.done(seq, self.sim_t - ls.offset_s, self.sim_t + self.dt - ls.offset_s)
            self._check_ready()

    def _check_ready(self) -> None:
        if not self._ready.is_set() and all(v.heartbeats_sent for v in self.vehicles):
            self._ready.set()

    async def wait_ready(self, timeout_s: float = 10.0) -> None:
        async with asyncio.timeout(timeout_s):
            await self._ready.wait()

    @property
    def ready(self) -> bool:
        return self._ready.is_set()

    async def stop(self) -> None:
        self._stop = True
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except (asyncio.CancelledError, Exception):
                pass
            self._task = None
        for v in self.vehicles:
            for link in v.links():
                link.close()
        if self._lockstep is not None:
            self._lockstep.close()
        self.backend.close()

    async def __aenter__(self) -> Fleet:
        await self.start()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.stop()

    # ---- convenience for tests --------------------------------------------------------
    def vehicle(self, sysid: int) -> VehicleSurface:
        for v in self.vehicles:
            if v.sysid == sysid:
                return v
        raise KeyError(sysid)


async def run_fleet(config: FleetConfig, on_ready=None, stop: asyncio.Event | None = None) -> None:
    """Run a fleet until ``stop`` is set (or forever); call ``on_ready(fleet)`` once ready."""
    async with Fleet(config) as fleet:
        await fleet.wait_ready(timeout_s=30.0)
        if on_ready is not None:
            on_ready(fleet)
        if stop is None:
            await asyncio.Event().wait()
        else:
            await stop.wait()
