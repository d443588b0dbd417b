"""The console on the kinematic model: ``swarmgcs console --backend kinematic --scenario S``.

A person flies the scenario's swarm itself: ``swarmgcs run``'s own runner
(``scenarios.kinematic.run_kinematic``) with the console's operator as its operator, each step
shown through its ``on_step`` hook and paced there to ``speed_factor`` times real time, through
the console's real UI (so whatever the runner's step becomes, the console flies the same). No vehicles, no MAVLink: the fleet grid shows one simulated row
per agent. Because the steps are the runner's, the session's recording (``RUN_DIR/inputs.jsonl``)
replayed with ``operator.kind = "replay"`` on the same seed flies the very same swarm: the
session ends by doing exactly that (``RUN_DIR/metrics.json`` is the replay's metrics, the
numbers ``swarmgcs run`` prints for it), and ``tests/scenarios/test_live_kinematic.py`` checks
that the flown and the replayed trajectories are the same to the bit.

What the backend cannot do, it refuses with one line: fleet actions (there are no vehicles: the
swarm flies from the first tick), and tuning changes during the flight (a replay flies the
scenario's tuning, so a change would make the recording replay into another flight).
"""

from __future__ import annotations

import asyncio
import json
import math
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs import swarm
from gcs.console.port_api import ConsoleEvent, PortStatus
from gcs.console.port_config import SourceTap
from gcs.link import Fleet
from gcs.loop import GroupResult, LoopSnapshot
from gcs.loop.aids import live_figures, mean_push_ned, pulled_toward_solid
from gcs.types import ControllerPair, CouzinParams, Environment, Tuning
from px4_contract import FlightMode
from scenarios.config import Scenario

__all__ = ["KinematicPort", "kinematic_fleet"]

LANDED_IN_AIR = 2  # MAV_LANDED_STATE_IN_AIR
MAX_LAG_S = 0.5  # a step later than this (wall clock) restarts the pacing from it


class _Stopped(Exception):
    """The operator quit before the scenario's duration."""


def kinematic_fleet(t_s: float, pos_ned: np.ndarray, vel_ned: np.ndarray) -> Fleet:
    """A ``Fleet`` table for the console's grid: one always-healthy simulated row per agent."""
    n = len(pos_ned)
    nan3, ones, zeros = np.full((n, 3), np.nan), np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
    yaw = np.arctan2(vel_ned[:, 1], vel_ned[:, 0]) if n else np.zeros(0)
    return Fleet(t_s=t_s, sysid=np.arange(1, n + 1), custom_mode=np.full(n, int(FlightMode.OFFBOARD)), armed=ones,
                 landed_state=np.full(n, LANDED_IN_AIR), pos_ned=pos_ned, vel_ned=vel_ned, pos_local_ned=pos_ned,
                 global_deg_m=nan3, home_deg_m=nan3, origin_deg_m=nan3,
                 attitude_rpy_rad=np.column_stack([np.zeros(n), np.zeros(n), yaw]), battery_voltage_v=np.full(n, np.nan),
                 battery_remaining_pct=np.full(n, np.nan), last_heard_s=np.full(n, t_s), last_heartbeat_s=np.full(n, t_s),
                 packet_loss=np.zeros(n), setpoint_age_s=np.zeros(n), streaming=ones, link_ok=ones, aligned=ones,
                 duplicate=zeros, rx_rejected=np.zeros(n, int), vehicle_rx_rejected=np.zeros(n, int), signed=zeros)


@dataclass(frozen=True, slots=True)
class _Tick:
    t_s: float
    pos_ned: np.ndarray
    heading_ned: np.ndarray


class KinematicPort:
    """A ``LoopPort`` over the kinematic model (see the module docstring)."""

    def __init__(self, scenario: Scenario, source: SourceTap | None, *, run_dir: Path, speed_factor: float = 1.0,
                 scenario_file: Path | None = None) -> None:
        if not speed_factor > 0:
            raise ValueError(f"speed_factor must be > 0, got {speed_factor!r}")
        self.scenario = scenario
        self.scenario_file = scenario_file
        self.environment: Environment = scenario.environment
        self.source = source
        self.run_dir = run_dir
        self.speed_factor = speed_factor
        self.status = PortStatus.STARTING
        self.status_detail = ""
        self.quit_result = None
        self.flies_vehicles = False  # the console hides what only vehicles have (the pre-flight panel)
        self.trajectory: list[_Tick] = []  # what was flown (positions and headings per step), for checks
        self.metrics: dict[str, Any] | None = None
        self._latest: LoopSnapshot | None = None
        self._events: deque[ConsoleEvent] = deque(maxlen=5000)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._done = threading.Event()
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ LoopPort
    @property
    def tuning(self) -> Tuning:
        return self.scenario.tuning

    @property
    def params(self) -> CouzinParams:
        return self.scenario.couzin

    @property
    def closed(self) -> bool:
        return self._done.is_set()

    def latest(self) -> LoopSnapshot | None:
        return self._latest

    def note(self, kind: str, detail: str) -> None:
        snap = self._latest
        with self._lock:
            self._events.append(ConsoleEvent(snap.t_s if snap is not None else 0.0, 0, kind, detail))

    def drain_events(self) -> list[ConsoleEvent]:
        with self._lock:
            out = list(self._events)
            self._events.clear()
        return out

    def set_tuning(self, tuning: Tuning) -> None:
        self.note("refused", "the kinematic backend flies the scenario's tuning (a replay must fly the same law); "
                             "the change was not applied")

    def set_params(self, params: CouzinParams) -> None:
        self.note("refused", "the kinematic backend flies the scenario's swarm parameters; the change was not applied")

    async def act(self, verb: str, **kwargs: Any) -> GroupResult:
        raise RuntimeError("the kinematic backend has no vehicles to command: the swarm flies from the first tick")

    async def wait_ready(self, timeout_s: float) -> None:
        if not await asyncio.to_thread(self._ready.wait, timeout_s):
            raise TimeoutError(f"the model did not start within {timeout_s} s")
        if self.status == PortStatus.FAILED:
            raise RuntimeError(self.status_detail)

    def start(self) -> None:
        self._thread = threading.Thread(target=self._main, name="swarmgcs-kinematic", daemon=True)
        self._thread.start()

    def close(self, timeout_s: float = 30.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)

    async def aclose(self, timeout_s: float = 30.0) -> None:
        await asyncio.to_thread(self.close, timeout_s)

    # ------------------------------------------------------------------ the model
    def _main(self) -> None:
        from scenarios.kinematic import run_kinematic

        sc = self.scenario
        self.status = PortStatus.READY
        self._ready.set()
        self.note("kinematic", f"{sc.n_agents} agents, {sc.duration_s:g} s at {self.speed_factor:g}x real time, seed {sc.seed}")
        self.note("kinematic", "no vehicles: fleet actions and tuning changes are refused")
        wall0: float | None = None  # the wall time of t = 0, set at the first step (after numba compiled)
        flown = 0

        def on_step(k: int, state: Any, pair: ControllerPair | None, u: np.ndarray | None, detail: Any) -> None:
            nonlocal flown, wall0
            flown = k + 1  # the recording holds this step's sample: a replay of flown steps ends here
            self.trajectory.append(_Tick(state.t_s, state.pos_ned, state.heading_ned))
            # pacing: shown when its time comes; the wait returns early only when quitting. A step
            # that comes late (the compile, a loaded box) moves the clock on instead of racing to
            # catch up: the person never sees the swarm fast-forward (the recording is per step)
            now = time.monotonic()
            if wall0 is None or now - (wall0 + state.t_s / self.speed_factor) > MAX_LAG_S:
                wall0 = now - state.t_s / self.speed_factor
            if self._stop.wait(max(0.0, wall0 + state.t_s / self.speed_factor - now)):
                raise _Stopped
            self._publish(k, state, pair, u, detail)

        try:
            # swarmgcs run's own runner, stepped with this port's operator: the flight is its flight
            run_kinematic(sc, operator=self.source, on_step=on_step)
            self.note("kinematic", f"the scenario's {sc.duration_s:g} s are flown; quit (ctrl+q) to leave")
        except _Stopped:
            self.note("quit", f"quit at t = {flown * sc.couzin.tau_s:.1f} s, before the scenario's {sc.duration_s:g} s")
        except Exception as exc:  # noqa: BLE001 - the UI shows it; the thread must not die silently
            self.status, self.status_detail = PortStatus.FAILED, f"{type(exc).__name__}: {exc}"
            self.note("error", self.status_detail)
        finally:
            self.status = PortStatus.CLOSING if self.status != PortStatus.FAILED else self.status
            if flown and self.status != PortStatus.FAILED:  # the recording is complete: the runner closed it
                self._replay_metrics(flown * sc.couzin.tau_s)
            if self.status != PortStatus.FAILED:
                self.status = PortStatus.CLOSED
            self._done.set()

    def _publish(self, tick: int, state: Any, pair: ControllerPair | None, u: np.ndarray | None, detail: Any) -> None:
        """The snapshot of the state a step reached, with the pair, influence and push that made it
        (``detail``: the runner's ``StepDetail`` of that step)."""
        n = state.n
        vel = state.vel_ned(self.scenario.couzin.speed_m_s)
        members = np.asarray(state.active, dtype=bool)
        alpha_u = np.asarray(detail.alpha_u_ned) if u is not None else np.zeros((n, 3))
        p, m = swarm.polarisation(state.heading_ned, members), swarm.milling(state.pos_ned, state.heading_ned, members)
        nn = swarm.nearest_neighbour_distances(state.pos_ned, members)
        fleet = kinematic_fleet(state.t_s, state.pos_ned, vel)
        toward = pulled_toward_solid(state.pos_ned, alpha_u, members, self.environment.walls) if u is not None else ()
        tuning = self.scenario.tuning
        influenced = pair is not None and tuning.alpha > 0 and max(pair.left.active_weight, pair.right.active_weight) > 0
        live = live_figures(detail, members, influenced)  # the step's own turn agreement, intrusion, bound flags
        self._latest = LoopSnapshot(
            tick=tick, t_s=state.t_s, fleet=fleet, members=members, swarm_running=True, tuning=self.scenario.tuning,
            params=self.scenario.couzin, heading_ned=state.heading_ned, u_ned=u if u is not None else np.zeros((n, 3)),
            vel_sp_ned=vel, polarisation=float(p), milling=float(m),
            min_separation_m=float(nn.min()) if nn.size else math.inf, left=(), events=(), tick_compute_s=0.0,
            autonomy_share=float(swarm.autonomy_share(detail.desired_ned, alpha_u if u is not None else None, members)),
            push_ned=mean_push_ned(alpha_u, members) if u is not None else np.zeros(3),
            pulled_toward_solid=tuple(int(s) for s in np.flatnonzero(toward) + 1) if u is not None else (), **live)

    def _replay_metrics(self, duration_s: float) -> None:
        """The flight's metrics: its recording replayed on the same seed for the time flown, as
        ``swarmgcs run replay.toml`` does."""
        inputs = self.run_dir / "inputs.jsonl"
        if self.scenario_file is None or not inputs.exists():
            return
        from scenarios.run import execute

        replay = self.run_dir / "replay.toml"
        replay.write_text(f"extends = {json.dumps(str(Path(self.scenario_file).resolve()))}\n\n[run]\n"
                          f"seed = {self.scenario.seed}\nduration_s = {duration_s!r}\n\n[operator]\nkind = \"replay\"\n"
                          f"file = {json.dumps(str(inputs.resolve()))}\n", encoding="utf-8")
        self.metrics = execute(replay, backend="kinematic", out_dir=self.run_dir / "replay", overrides={}, plots=False,
                               quiet=True)
        (self.run_dir / "metrics.json").write_text(json.dumps(self.metrics, indent=1, default=float) + "\n",
                                                   encoding="utf-8")
        self.note("kinematic", f"metrics.json: traversed={self.metrics.get('traversed')} "
                               f"traverse_time_s={self.metrics.get('traverse_time_s')}")
