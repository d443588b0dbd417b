"""Frozen data for console tests: hand-built fleets and snapshots, a fake LoopPort, and the
helpers the end-to-end tests share (bounded waits, confirmed actions, lockstep vehicles)."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from gcs.console.port_api import ConsoleEvent, PortStatus
from gcs.console.port_config import GcsPortConfig, SourceTap
from gcs.link import Fleet
from gcs.loop import ActionRow, GroupResult, LoopSnapshot
from gcs.types import CouzinParams, Environment, Tuning, Wall
from px4_contract import FlightMode

CANYON = Environment(ground=True, ceiling_d_m=-60.0, min_separation_m=1.0,
                     walls=(Wall(60.0, 4.0, 16.0, 24.0),),
                     geofence_min_ned=np.array([-100.0, -100.0, -80.0]), geofence_max_ned=np.array([150.0, 100.0, 0.0]))


def make_fleet(n: int, *, t_s: float = 100.0, lost: tuple[int, ...] = (), spacing_m: float = 5.0,
               center_ne: tuple[float, float] = (20.0, 0.0), battery_pct: float = 80.0) -> Fleet:
    """n vehicles (sysid 1..n) flying north in OFFBOARD on a grid; ``lost`` sysids unheard for 3 s."""
    side = max(1, math.ceil(math.sqrt(n)))
    k = np.arange(n)
    pos = np.stack([center_ne[0] + (k // side - side / 2) * spacing_m, center_ne[1] + (k % side - side / 2) * spacing_m,
                    np.full(n, -20.0)], axis=1)
    vel = np.tile([3.0, 0.0, 0.0], (n, 1))
    sysid = k + 1
    lost_mask = np.isin(sysid, lost)
    last_hb = np.where(lost_mask, t_s - 3.0, t_s - 0.1)
    nan3 = np.full((n, 3), np.nan)
    return Fleet(
        t_s=t_s, sysid=sysid, custom_mode=np.full(n, int(FlightMode.OFFBOARD)), armed=np.ones(n, bool),
        landed_state=np.full(n, 2), pos_ned=pos, vel_ned=vel, pos_local_ned=pos.copy(), global_deg_m=nan3,
        home_deg_m=nan3, origin_deg_m=nan3, attitude_rpy_rad=np.zeros((n, 3)),
        battery_voltage_v=np.full(n, 16.0), battery_remaining_pct=np.full(n, battery_pct), last_heard_s=last_hb,
        last_heartbeat_s=last_hb, packet_loss=np.zeros(n), setpoint_age_s=np.full(n, 0.05),
        streaming=np.ones(n, bool), link_ok=~lost_mask, aligned=np.ones(n, bool), duplicate=np.zeros(n, bool),
        rx_rejected=np.zeros(n, int), vehicle_rx_rejected=np.zeros(n, int), signed=np.zeros(n, bool))


def make_snapshot(fleet: Fleet, *, tick: int = 1000, tuning: Tuning | None = None,
                  params: CouzinParams | None = None) -> LoopSnapshot:
    n = fleet.n
    members = fleet.link_ok.copy()
    return LoopSnapshot(
        tick=tick, t_s=fleet.t_s, fleet=fleet, members=members, swarm_running=True,
        tuning=tuning or Tuning(5.0, 1.0, 0.5), params=params or CouzinParams(dr_o=6.0, dr_a=14.0),
        heading_ned=np.tile([1.0, 0.0, 0.0], (n, 1)), u_ned=np.tile([0.0, 0.1, 0.0], (n, 1)),
        vel_sp_ned=fleet.vel_ned.copy(), polarisation=0.97, milling=0.05, min_separation_m=5.0,
        left=tuple(int(s) for s, ok in zip(fleet.sysid, fleet.link_ok, strict=True) if not ok),
        events=(), tick_compute_s=0.002)


class FakePort:
    """A LoopPort that serves one snapshot (tests replace ``snap``) and records what it is sent."""

    def __init__(self, snap: LoopSnapshot | None, environment: Environment = CANYON,
                 source: SourceTap | None = None, act_result: Callable[[str, dict[str, Any]], GroupResult] | None = None
                 ) -> None:
        self.snap = snap
        self.environment = environment
        self.source = source
        self.run_dir = None
        self.status = PortStatus.READY
        self.status_detail = ""
        self._tuning = snap.tuning if snap is not None else Tuning(5.0, 1.0, 0.5)
        self._params = snap.params if snap is not None else CouzinParams()
        self.tunings: list[Tuning] = []
        self.params_sent: list[CouzinParams] = []
        self.actions: list[tuple[str, dict[str, Any]]] = []
        self.events: list[ConsoleEvent] = []
        self.closed = False
        self.act_result = act_result

    @property
    def tuning(self) -> Tuning:
        return self._tuning

    @property
    def params(self) -> CouzinParams:
        return self._params

    def latest(self) -> LoopSnapshot | None:
        return self.snap

    def drain_events(self) -> list[ConsoleEvent]:
        out, self.events = self.events, []
        return out

    def set_tuning(self, tuning: Tuning) -> None:
        self.tunings.append(tuning)

    def set_params(self, params: CouzinParams) -> None:
        self.params_sent.append(params)

    async def act(self, verb: str, **kwargs: Any) -> GroupResult:
        self.actions.append((verb, kwargs))
        if self.act_result is not None:
            return self.act_result(verb, kwargs)
        sysids = [int(s) for s in self.snap.fleet.sysid] if self.snap is not None else []
        sysids = [int(s) for s in kwargs.get("sysids") or sysids]  # as Gcs does: sysids=None is everyone
        return GroupResult(verb, tuple(ActionRow(s, True, "accepted") for s in sysids))

    async def wait_ready(self, timeout_s: float) -> None:
        return None

    async def aclose(self, timeout_s: float = 30.0) -> None:
        self.closed = True


def in_lockstep(cfg: GcsPortConfig, port_offset: int) -> GcsPortConfig:
    """The console's embedded vehicles stepping on the GCS's lockstep clock (gcs.loop.lockstep), on
    the last GCS-link port of the test's own port block (``gcs.chaos.rig.fixed_lockstep_address``):
    offboard loss, take-off and landing are then on simulated time whatever the box's load, and
    only the key presses are on wall time. On their own clocks at 2-3x, a starved loop at load 12
    let all vehicles fall out of OFFBOARD before the swarm started (2026-12-25)."""
    from gcs.chaos.rig import fixed_lockstep_address

    assert cfg.vehicles is not None, "lockstep needs the console's own (embedded) vehicles"
    address = fixed_lockstep_address(port_offset)
    cfg.vehicles = dataclasses.replace(cfg.vehicles, lockstep=address)
    cfg.lockstep = address
    return cfg


# A liveness bound, not a speed target: the console's loop runs in another thread or process,
# which on a 2-core box at load 10-12 (make test's last minutes with a CPU hog) waits seconds for
# the CPU; 10 s failed the e2e test's "sysid 2 out of the swarm" once there (2026-12-25). A broken
# condition still fails, 30 s later.
WAIT_S = 30.0


async def wait_for(pilot: Any, condition: Callable[[], bool], timeout_s: float = WAIT_S, what: str = "condition",
                   state: Callable[[], str] | None = None) -> None:
    """Let the app run until ``condition()`` holds; fail after ``timeout_s`` (wall clock), saying
    ``state()`` (what was seen instead) when given."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            seen = f": {state()}" if state is not None else ""
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}{seen}")
        await pilot.pause(0.05)


async def confirmed_actions(pilot: Any, app: Any, screen: Any, steps: tuple[tuple[str, str, float], ...]) -> None:
    """Press each (key, verb, timeout) of ``steps``, answer its y/n with y, and wait for its
    per-vehicle result, which must be all ok (end-to-end tests: arm, take off, start)."""
    from gcs.console.screens import ConfirmAction

    for key, verb, timeout in steps:
        await pilot.press(key)
        await wait_for(pilot, lambda: isinstance(app.screen, ConfirmAction), what=f"{verb}: y/n")
        await pilot.press("y")
        await wait_for(pilot, lambda v=verb: v in screen.last_result, timeout_s=timeout, what=verb)
        assert screen.last_result[verb].ok, screen.last_result[verb].describe()
