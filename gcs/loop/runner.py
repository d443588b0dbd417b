"""The fixed-rate loop: fleet snapshot -> swarm step -> influence -> safety -> setpoints -> link.

``SwarmLoop.run`` ticks at ``rate_hz`` on the link's clock (default 1/tau_s, the model's own
step). Vehicles that are lost (no HEARTBEAT for ``lost_after_s``), out of OFFBOARD, unaligned or
duplicated leave the neighbour sets the same tick and are reported; they rejoin when healthy
again. The link keeps re-sending the last setpoints on its own timer, so a slow tick never
starves a vehicle's offboard watchdog.
"""

from __future__ import annotations

import asyncio
import json
import math
import time
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gcs import swarm
from gcs.link import Fleet, Link, LinkEvent
from gcs.link.fleet import FleetTable
from gcs.loop._tick_kernel import select_rows
from gcs.loop.aids import live_figures, mean_push_ned, pulled_toward_solid
from gcs.loop.preflight import PreflightReport
from gcs.loop.tick import TickInput, TickOutput, compute_tick_fused, initial_heading
from gcs.loop.tick_costs import TickCosts
from gcs.loop.ticklog import TickLog, tuning_changes
from gcs.loop.waves import WaveProgress
from gcs.safety import SafetyConfig
from gcs.segments import check_config_sizes_mb, mb_to_bytes
from gcs.types import ControllerPair, ControllerPose, CouzinParams, Environment, SwarmView, Tuning, idle_pose
from px4_contract import FlightMode

__all__ = ["LoopConfig", "LoopEvent", "LoopSnapshot", "SwarmLoop"]

_SYSIDS = 256  # MAVLink sysids 0..255: the per-vehicle tables have one row each
_OFFBOARD = int(FlightMode.OFFBOARD)


@dataclass(frozen=True, slots=True)
class LoopConfig:
    rate_hz: float | None = None  # None: 1 / params.tau_s
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    seed: int = 0
    log_path: Path | None = None
    # the tick log's segments and disk budget (gcs/loop/ticklog.py; None: one file, kept whole)
    log_segment_mb: float | None = None
    log_budget_mb: float | None = None
    send_now: bool = True  # hand each tick's setpoints to the socket at once (lowest latency)
    yaw_rate_max_rad_s: float = math.radians(90.0)  # yaw setpoints turn no faster than this
    # read the telemetry in one batch just before each tick (Link.poll) rather than on every
    # burst's arrival, unless something waits for a reply
    poll_telemetry: bool = True

    def __post_init__(self) -> None:
        check_config_sizes_mb("LoopConfig", "log_segment_mb", self.log_segment_mb, "log_budget_mb", self.log_budget_mb)


@dataclass(frozen=True, slots=True)
class LoopEvent:
    t_s: float
    sysid: int
    kind: str  # "left_swarm" | "joined_swarm" | "excluded" | "included" | "source_failed" | "tick_failed" | "tuning"
    detail: str = ""


@dataclass(frozen=True, slots=True, eq=False)
class LoopSnapshot:
    """What the console and the scenario runner read after each tick."""

    tick: int
    t_s: float
    fleet: Fleet
    members: np.ndarray  # (N,) bool, slots as in fleet
    swarm_running: bool
    tuning: Tuning
    params: CouzinParams
    heading_ned: np.ndarray  # (N,3)
    u_ned: np.ndarray  # (N,3)
    vel_sp_ned: np.ndarray  # (N,3)
    polarisation: float
    milling: float
    min_separation_m: float
    left: tuple[int, ...]  # sysids in the swarm set but not members this tick (lost / out of OFFBOARD)
    events: tuple[LinkEvent | LoopEvent, ...]  # new since the previous snapshot
    tick_compute_s: float  # wall time spent in this tick
    autonomy_share: float = math.nan  # mean |d_i| / (|d_i| + |alpha u_i|) over members (1: no influence)
    excluded: tuple[int, ...] = ()  # sysids the operator took out of the swarm (``SwarmLoop.exclude``)
    preflight: PreflightReport | None = None  # per-vehicle failsafe verdicts (gcs.loop.preflight)
    # the operator's aids (gcs.loop.aids): the mean push alpha*u over members as applied (units
    # of d_i), and the sysids of members near a wall's solid part whose push points into it
    push_ned: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pulled_toward_solid: tuple[int, ...] = ()
    # this tick's autonomy figures of the science (gcs.loop.aids.live_figures), None until the
    # tick carries them or while no hand influences the swarm
    turn_agreement: float | None = None
    intrusion_median: float | None = None
    bound_bind_fraction: float | None = None
    waves: WaveProgress | None = None  # the last land/RTL-in-waves action's progress (gcs.loop.waves)


class SwarmLoop:
    def __init__(self, link: Link, *, params: CouzinParams, environment: Environment, tuning: Tuning,
                 source: object | None = None, config: LoopConfig = LoopConfig()) -> None:
        self.link = link
        self.params = params
        self.environment = environment
        self.tuning = tuning
        self.source = source  # vr_input ControllerSource: sample(t_s, view) -> ControllerPair
        self.config = config
        self.rng = np.random.default_rng(config.seed)
        self._swarm_set: set[int] = set()
        self._excluded: set[int] = set()  # out of the swarm by the operator's word, until ``include``
        self._members_prev: set[int] = set()
        # per-sysid tables (row = sysid), so that a tick does no per-vehicle Python work
        self._in_set = np.zeros(_SYSIDS, dtype=bool)  # mirrors _swarm_set
        self._out = np.zeros(_SYSIDS, dtype=bool)  # mirrors _excluded
        self._heading = np.zeros((_SYSIDS, 3))  # the model's heading per vehicle
        self._heading_known = np.zeros(_SYSIDS, dtype=bool)
        self._yaw = np.zeros(_SYSIDS)  # the last yaw setpoint per vehicle
        self._yaw_known = np.zeros(_SYSIDS, dtype=bool)
        self._tick = 0
        self._running = False
        self._stop = asyncio.Event()
        self._snapshot: LoopSnapshot | None = None
        self._new_snapshot = asyncio.Event()
        self._event_cursor = 0
        self.preflight: PreflightReport | None = None
        self.waves: WaveProgress | None = None
        self._pending_loop_events: list[LoopEvent] = []
        self._log = (TickLog(config.log_path, segment_bytes=mb_to_bytes(config.log_segment_mb),
                             budget_bytes=mb_to_bytes(config.log_budget_mb))
                     if config.log_path is not None else None)
        self.tick_listeners: list[Callable[[LoopSnapshot, TickOutput | None], None]] = []
        # wall and CPU time per tick (CPU: what the tick costs, whatever else runs), bounded
        self.tick_costs = TickCosts()
        self.late_ticks = 0
        self.source_errors = 0
        self.tick_errors = 0
        self.last_pair: ControllerPair | None = None
        self.pair_sample_perf: float = math.nan  # perf_counter when the last pair was sampled

    @property
    def rate_hz(self) -> float:
        return self.config.rate_hz if self.config.rate_hz is not None else 1.0 / self.params.tau_s

    @property
    def swarm_running(self) -> bool:
        return bool(self._swarm_set - self._excluded)

    @property
    def excluded(self) -> frozenset[int]:
        return frozenset(self._excluded)

    @property
    def tick_log(self) -> TickLog | None:
        """The tick log being written (None without ``LoopConfig.log_path``)."""
        return self._log

    def set_tuning(self, tuning: Tuning) -> None:
        """Use ``tuning`` from the next tick on. A change is a ``tuning`` loop event naming every
        influence key that moved (``{"key": [old, new]}``), so the tick log (``ticks.jsonl``)
        says which tick it was made before; each tick's line carries the tuning it used."""
        changes = tuning_changes(self.tuning, tuning)
        self.tuning = tuning
        if changes:
            self._pending_loop_events.append(LoopEvent(self.link.clock.now(), 0, "tuning",
                                                       json.dumps(changes, separators=(",", ":"))))

    def exclude(self, sysids: list[int]) -> None:
        """The operator takes these vehicles out of the swarm until ``include``: from the next tick
        they are not agents (nobody's neighbour, no Couzin setpoints); while the link still streams
        to them they get zero-velocity setpoints (held still). Being in the swarm set or not does
        not matter: a fleet-wide start leaves them out (``Gcs`` skips them)."""
        new = {int(s) for s in sysids} - self._excluded
        self._excluded.update(new)
        self._out[list(new)] = True
        t_s = self.link.clock.now()
        self._pending_loop_events.extend(LoopEvent(t_s, s, "excluded", "by the operator") for s in sorted(new))

    def include(self, sysids: list[int]) -> None:
        """Undo ``exclude``: the vehicles are swarm candidates again (members once in the swarm
        set, in OFFBOARD and streamed). Their model heading and yaw start afresh from their
        velocity and attitude, not from where they were when they left."""
        back = {int(s) for s in sysids} & self._excluded
        self._excluded.difference_update(back)
        rows = list(back)
        self._out[rows] = False
        self._heading_known[rows] = False
        self._yaw_known[rows] = False
        t_s = self.link.clock.now()
        for s in sorted(back):
            self._pending_loop_events.append(LoopEvent(t_s, s, "included", "by the operator"))

    def add_to_swarm(self, sysids: list[int]) -> None:
        new = [int(s) for s in sysids]
        self._swarm_set.update(new)
        self._in_set[new] = True

    def preset_headings(self, headings: dict[int, np.ndarray]) -> None:
        """The model headings vehicles start the swarm with (instead of along their velocity or
        yaw), e.g. random as the kinematic backend spawns them."""
        for s, h in headings.items():
            v = np.asarray(h, dtype=float)
            self._heading[int(s)] = v / np.linalg.norm(v)
            self._heading_known[int(s)] = True

    def remove_from_swarm(self, sysids: list[int] | None = None) -> None:
        if sysids is None:
            self._swarm_set.clear()
            self._in_set[:] = False
        else:
            gone = [int(s) for s in sysids]
            self._swarm_set.difference_update(gone)
            self._in_set[gone] = False

    def snapshot(self) -> LoopSnapshot | None:
        return self._snapshot

    async def snapshots(self) -> AsyncIterator[LoopSnapshot]:
        """Each new snapshot; a slow reader skips to the latest (a one-slot buffer)."""
        while self._running or self._snapshot is not None:
            await self._new_snapshot.wait()
            self._new_snapshot.clear()
            if self._snapshot is not None:
                yield self._snapshot
            if not self._running:
                return

    def stop(self) -> None:
        self._stop.set()

    def warm_up(self, sizes: tuple[int, ...] = (4, 300)) -> float:
        """Run the control law once on dummy fleets so that its JIT-compiled kernels are built
        now, before any vehicle depends on the loop (a first compile can take seconds, which
        would otherwise starve every vehicle's offboard watchdog). Returns the seconds spent."""
        t0 = time.perf_counter()
        # the Fleet's gathers and the selection pass, on Fleets as the link builds them: the
        # columns of a Fleet of one row are contiguous, of more not (two numba specialisations)
        table = FleetTable()
        for ids in ((1,), (1, 2)):
            dummy = table.build({s: table.new_record(s, 0.0) for s in ids}, 0.0, 1.0)
            self._select(dummy, dummy.sysid.astype(np.intp))
        for n in sizes:
            ang = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
            pos = np.stack([3 * n ** 0.5 * np.cos(ang), 3 * n ** 0.5 * np.sin(ang), np.full(n, -20.0)], axis=1)
            ones = np.ones(n, dtype=bool)
            head = np.tile([1.0, 0.0, 0.0], (n, 1))
            # the tick's compiled call with and without an operator, with the arguments a tick passes
            for pair in (None, ControllerPair(ControllerPose(pos[0], np.array([1.0, 0.0, 0.0]), np.zeros(3), True, True,
                                                             0.0), idle_pose())):
                out, _ = compute_tick_fused(TickInput(pos, np.zeros((n, 3)), ones, ones, head, np.zeros(n), pair,
                                                      self.tuning, self.params, self.environment, self.config.safety,
                                                      0.0, report_age_s=np.zeros(n), loss=np.zeros(n)),
                                            np.random.default_rng(0), ones)
            swarm.polarisation(out.heading_ned, ones)
            swarm.milling(pos, out.heading_ned, ones)
            swarm.nearest_neighbour_distances(pos, ones)
            swarm.safety_events(pos, ones, self.environment)
            swarm.count_groups(pos, ones, self.params.r_a)
        return time.perf_counter() - t0

    async def run(self) -> None:
        clock = self.link.clock
        period = 1.0 / self.rate_hz
        self._running = True
        next_t = clock.now()
        poll = self.config.poll_telemetry
        try:
            while not self._stop.is_set():
                if poll:
                    self.link.poll()  # the telemetry queued since the last tick, in one batch (Link.poll)
                try:
                    self.tick_once()
                except Exception as exc:  # noqa: BLE001 - never leave the link streaming stale velocities
                    self._hold_after_error(exc)
                next_t += period
                if next_t < clock.now():
                    self.late_ticks += 1
                    next_t = clock.now() + period
                await clock.sleep_until(next_t)
        finally:
            if poll:
                self.link.stop_polling()
            self._running = False
            self._new_snapshot.set()
            if self._log is not None:
                self._log.close()

    def tick_once(self) -> LoopSnapshot:
        wall0 = time.perf_counter()
        cpu0 = time.thread_time()
        link = self.link
        fleet = link.fleet()
        t_s = fleet.t_s
        sysids = fleet.sysid
        n = fleet.n
        rows = sysids.astype(np.intp)
        out_now, in_set, eligible, members, present, heading, yaw, joining_n = self._select(fleet, rows)
        report_age = fleet.position_age_s()  # by the vehicles' own stamps (gcs/link/position_time.py)
        member_ids = set(sysids[members].tolist())
        self._swarm_events(t_s, fleet, in_set, eligible, member_ids)
        if joining_n:
            joining = np.flatnonzero(~self._heading_known[rows])
            self._heading[rows[joining]] = initial_heading(fleet.vel_ned[joining], fleet.attitude_rpy_rad[joining, 2])
            self._heading_known[rows[joining]] = True
            heading = self._heading[rows]
        pair = None
        if self.source is not None and members.any():
            view = SwarmView(t_s, fleet.pos_ned[members], fleet.vel_ned[members], self.environment, self.tuning)
            self.pair_sample_perf = time.perf_counter()
            try:
                pair = self.source.sample(t_s, view)  # type: ignore[attr-defined]
            except Exception as exc:  # noqa: BLE001 - a VR driver or recording error must not stop the swarm
                self.source_errors += 1
                if self.source_errors == 1 or self.source_errors % 100 == 0:
                    self._pending_loop_events.append(
                        LoopEvent(t_s, 0, "source_failed", f"{type(exc).__name__}: {exc} (x{self.source_errors})"))
                pair = None  # no influence this tick: the swarm flies on its own rules
            self.last_pair = pair
        out: TickOutput | None = None
        if members.any():
            # compute_tick and the snapshot's metrics in one compiled call (tick.py, _tick_kernel.py)
            out, metrics = compute_tick_fused(
                TickInput(fleet.pos_ned, fleet.vel_ned, present, members, heading, yaw, pair, self.tuning, self.params,
                          self.environment, self.config.safety, t_s, dt_s=1.0 / self.rate_hz,
                          yaw_rate_max_rad_s=self.config.yaw_rate_max_rad_s, report_age_s=report_age,
                          loss=fleet.packet_loss),
                self.rng, members)
            p_group, m_group, min_sep = metrics.polarisation, metrics.milling, metrics.min_separation_m
        else:
            p_group = m_group = math.nan
            nn = (swarm.nearest_neighbour_distances(np.nan_to_num(fleet.pos_ned), present) if present.sum() > 1
                  else np.zeros(0))
            min_sep = float(nn.min()) if nn.size else math.inf
        if out is not None:
            member_rows = rows[members]
            self._heading[member_rows] = out.heading_ned[members]
            self._yaw[member_rows] = out.yaw_sp_rad[members]
            self._yaw_known[member_rows] = True
            link.set_velocity_setpoints(sysids[members].tolist(), out.vel_sp_ned[members], out.yaw_sp_rad[members],
                                        send_now=self.config.send_now)
        # vehicles in the swarm set but not members right now, and excluded ones, are held (zero
        # velocity) while the link streams to them
        held_mask = (in_set | out_now) & ~members
        if held_mask.any():
            held_rows = rows[held_mask]
            link.set_velocity_setpoints(held_rows.tolist(), np.zeros((len(held_rows), 3)),
                                        np.where(self._yaw_known[held_rows], self._yaw[held_rows], 0.0))
        link_events, self._event_cursor = link.events(self._event_cursor)
        loop_events, self._pending_loop_events = self._pending_loop_events, []
        head_out = out.heading_ned if out is not None else heading
        push, toward, live = np.zeros(3), (), {}
        if out is not None and pair is not None:
            push = mean_push_ned(out.alpha_u_ned, members)
            influenced = self.tuning.alpha > 0 and max(pair.left.active_weight, pair.right.active_weight) > 0
            live = live_figures(out, members, influenced)
            if self.environment.walls:
                toward = tuple(sysids[pulled_toward_solid(fleet.pos_ned, out.alpha_u_ned, members,
                                                          self.environment.walls)].tolist())
        compute_s = time.perf_counter() - wall0
        snap = LoopSnapshot(
            tick=self._tick, t_s=t_s, fleet=fleet, members=members, swarm_running=self.swarm_running,
            tuning=self.tuning, params=self.params, heading_ned=head_out,
            u_ned=out.u_ned if out is not None else np.zeros((n, 3)),
            vel_sp_ned=out.vel_sp_ned if out is not None else np.zeros((n, 3)),
            polarisation=p_group, milling=m_group,
            autonomy_share=out.autonomy_share if out is not None else math.nan, min_separation_m=min_sep,
            left=tuple(sysids[in_set & ~members].tolist()),
            events=tuple(link_events) + tuple(loop_events), tick_compute_s=compute_s,
            excluded=tuple(sorted(self._excluded)), preflight=self.preflight, waves=self.waves,
            push_ned=push, pulled_toward_solid=toward, **live,
        )
        if self._log is not None:
            self._log.write(
                tick=self._tick, t_s=t_s, tuning=self.tuning, pair=pair, sysids=sysids, members=members,
                u_ned=snap.u_ned, desired_ned=out.desired_ned if out is not None else np.zeros((n, 3)),
                vel_sp_ned=snap.vel_sp_ned, yaw_sp_rad=out.yaw_sp_rad if out is not None else np.nan_to_num(yaw),
                events=[{"t_s": round(e.t_s, 4), "sysid": e.sysid, "kind": str(e.kind), "detail": e.detail}
                        for e in snap.events],
                extra={"p_group": p_group, "m_group": m_group, "autonomy_share": snap.autonomy_share,
                       "pos_ned": np.round(np.nan_to_num(fleet.pos_ned), 3).tolist(),
                       "vel_ned": np.round(np.nan_to_num(fleet.vel_ned), 3).tolist()})
        self._tick += 1
        self.tick_costs.add(time.perf_counter() - wall0, time.thread_time() - cpu0)
        self._snapshot = snap
        self._new_snapshot.set()
        for listener in self.tick_listeners:
            listener(snap, out)
        return snap

    def _select(self, fleet: Fleet, rows: np.ndarray) -> tuple:
        """In one compiled pass (``_tick_kernel.select_rows``), per Fleet row: excluded by the
        operator (out_now); in the swarm set and not excluded (in_set); healthy, in OFFBOARD and
        streamed (eligible); in_set & eligible (members); aligned with a finite position and not
        a duplicate (present); the model heading; the last yaw setpoint, else the vehicle's yaw
        (NaN when unknown: the law reads NaN as 0); and how many have no model heading yet."""
        n = fleet.n
        out_now, in_set, eligible, members, present = (np.empty(n, dtype=bool) for _ in range(5))
        heading = np.empty((n, 3))
        yaw = np.empty(n)
        telemetry_ok = fleet.telemetry_ok
        joining_n = select_rows(rows, self._out, self._in_set, self._heading, self._heading_known, self._yaw,
                                self._yaw_known, fleet.link_ok, fleet.aligned, fleet.duplicate,
                                telemetry_ok if telemetry_ok is not None else fleet.aligned, telemetry_ok is not None,
                                fleet.custom_mode, _OFFBOARD, fleet.streaming, fleet.pos_ned, fleet.attitude_rpy_rad,
                                out_now, in_set, eligible, members, present, heading, yaw)
        return out_now, in_set, eligible, members, present, heading, yaw, joining_n

    def _hold_after_error(self, exc: Exception) -> None:
        """A tick failed: hold every vehicle of the swarm still (zero velocity) rather than let
        the link keep re-sending the last velocities, and say so."""
        self.tick_errors += 1
        held = sorted(self._swarm_set | self._excluded)
        if held:
            self.link.set_velocity_setpoints(held, np.zeros((len(held), 3)),
                                             np.where(self._yaw_known[held], self._yaw[held], 0.0), send_now=True)
        self._pending_loop_events.append(LoopEvent(self.link.clock.now(), 0, "tick_failed",
                                                   f"{type(exc).__name__}: {exc}; swarm held"))

    def _swarm_events(self, t_s: float, fleet: Fleet, in_set: np.ndarray, eligible: np.ndarray,
                      member_ids: set[int]) -> None:
        for s in self._members_prev - member_ids:
            if s in self._swarm_set or s in self._excluded:
                k = fleet.slot_of(s) if s in fleet.sysid else None
                why = "excluded by the operator" if s in self._excluded else "gone" if k is None else ("lost" if not fleet.link_ok[k] else
                                                 "out of OFFBOARD" if not fleet.in_offboard[k] else
                                                 "duplicate" if fleet.duplicate[k] else
                                                 "bad telemetry" if fleet.telemetry_ok is not None
                                                 and not fleet.telemetry_ok[k] else "not streaming")
                self._pending_loop_events.append(LoopEvent(t_s, s, "left_swarm", why))
        for s in member_ids - self._members_prev:
            self._pending_loop_events.append(LoopEvent(t_s, s, "joined_swarm"))
        self._members_prev = member_ids
