"""``Gcs``: the small async API the console and the scenario runner both use.

    async with Gcs.open(GcsConfig(...), params=..., environment=..., tuning=...) as gcs:
        await gcs.wait_for_vehicles(16)
        print((await gcs.arm_all()).describe())
        await gcs.takeoff_all(alt_m=10.0)
        await gcs.start_swarm()
        async for snap in gcs.snapshots(): ...        # LoopSnapshot after each tick
        gcs.set_tuning(gcs.tuning.replace(alpha=2.0))
        await gcs.land_all()

Nothing behind it is reachable from here on purpose: the console sees snapshots and sends
verbs. Every verb returns a :class:`~gcs.loop.actions.GroupResult` (per-vehicle table).
"""

from __future__ import annotations

import asyncio
import gc
import math
from collections.abc import AsyncIterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Self

from gcs.clock import Clock, RealClock
from gcs.frames import GeoPoint
from gcs.link import Fleet, Link, LinkConfig, LinkEvent
from gcs.link.transport import EndpointFactory, open_udp_endpoint
from gcs.link.mission import MissionItem
from gcs.loop import actions, batch
from gcs.loop.actions import ActionRow, GroupResult, KillMethod
from gcs.loop.proof import LANDED
from gcs.loop.waves import Spacing, WavePlan, WaveProgress, run_waves
from px4_contract.mavlink_enums import MavMissionType
from gcs.loop.preflight import PreflightPolicy, PreflightReport
from gcs.loop.preflight_io import check_all
from gcs.loop.runner import LoopConfig, LoopSnapshot, SwarmLoop
from gcs.types import CouzinParams, Environment, Tuning

__all__ = ["Gcs", "GcsConfig"]


@dataclass(frozen=True, slots=True)
class GcsConfig:
    link: LinkConfig = field(default_factory=LinkConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)
    reference: GeoPoint | None = None  # world NED origin; None: the first vehicle's origin
    speed_factor: float = 1.0
    # failsafe parameters and fence set and checked before take-off; None: no pre-flight check
    # (scripted peers that are no PX4); override_preflight: start even if a vehicle would not fail safe
    preflight: PreflightPolicy | None = field(default_factory=PreflightPolicy)
    override_preflight: bool = False


class Gcs:
    def __init__(self, link: Link, loop: SwarmLoop) -> None:
        self._link = link
        self._loop = loop
        self._loop_task: asyncio.Task[None] | None = None
        self._policy: PreflightPolicy | None = PreflightPolicy()
        self._report = PreflightReport()
        self._waves: WaveProgress | None = None
        self._waves_abort = asyncio.Event()

    @staticmethod
    def open(config: GcsConfig, *, params: CouzinParams, environment: Environment, tuning: Tuning,
             source: object | None = None, clock: Clock | None = None,
             endpoint_factory: EndpointFactory = open_udp_endpoint) -> Gcs:
        """Build (not start) a GCS; ``async with`` starts the link and the loop and stops both."""
        clock = clock if clock is not None else RealClock(config.speed_factor)
        link = Link(config.link, clock=clock, reference=config.reference, endpoint_factory=endpoint_factory)
        loop = SwarmLoop(link, params=params, environment=environment, tuning=tuning, source=source,
                         config=config.loop)
        gcs = Gcs(link, loop)
        gcs._policy = config.preflight
        gcs._set_report(PreflightReport(override=config.override_preflight))
        return gcs

    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def start(self) -> None:
        self._loop.warm_up()  # JIT compile before any vehicle depends on us
        # everything loaded so far (modules, JIT code, dialect tables) lives as long as the
        # process: keep it out of the cyclic collector's generations, so that its full passes
        # (a pause of milliseconds in the tick's p99) scan only what the flight allocates
        gc.collect()
        gc.freeze()
        await self._link.start()
        self._loop_task = asyncio.ensure_future(self._loop.run())

    async def close(self) -> None:
        self._loop.stop()
        if self._loop_task is not None:
            self._loop_task.cancel()
            await asyncio.gather(self._loop_task, return_exceptions=True)
        await self._link.close()

    # ---------------------------------------------------------------- reading
    @property
    def clock(self) -> Clock:
        return self._link.clock

    @property
    def tuning(self) -> Tuning:
        return self._loop.tuning

    @property
    def params(self) -> CouzinParams:
        return self._loop.params

    def fleet(self) -> Fleet:
        return self._link.fleet()

    def snapshot(self) -> LoopSnapshot | None:
        return self._loop.snapshot()

    def snapshots(self) -> AsyncIterator[LoopSnapshot]:
        return self._loop.snapshots()

    def events(self, since: int = 0) -> tuple[list[LinkEvent], int]:
        return self._link.events(since)

    async def wait_for_vehicles(self, count: int | None = None, sysids: Sequence[int] | None = None, *,
                                timeout_s: float = 20.0) -> list[int]:
        """Bounded wait until the vehicles are heard *and* aligned into the world frame."""
        return await self._link.wait_for_vehicles(count, sysids, aligned=True, timeout_s=timeout_s)

    # ---------------------------------------------------------------- tuning
    def set_tuning(self, tuning: Tuning) -> None:
        """From the next tick on; the change is a ``tuning`` event in the tick log."""
        self._loop.set_tuning(tuning)

    def set_params(self, params: CouzinParams) -> None:
        self._loop.params = params

    def set_source(self, source: object | None) -> None:
        self._loop.source = source

    # ---------------------------------------------------------------- group verbs
    def _targets(self, sysids: Sequence[int] | None, *, joining: bool = False) -> list[int]:
        """The sysids given, else every heard, non-duplicate vehicle; with ``joining`` (verbs that
        bring vehicles into the air or the swarm) the fleet-wide set leaves out the vehicles the
        operator excluded (``leave_swarm``): they stay out until ``rejoin_swarm``."""
        if sysids is not None:
            return [int(s) for s in sysids]
        fleet = self._link.fleet()
        skip = self._loop.excluded if joining else frozenset()
        return [int(s) for s, dup in zip(fleet.sysid, fleet.duplicate, strict=True) if not dup and int(s) not in skip]

    async def arm_all(self, sysids: Sequence[int] | None = None) -> GroupResult:
        """Pre-flight every target again first (failsafes set and fence uploaded while still on the
        ground, also into a vehicle that rebooted since), then arm. Excluded vehicles are left out
        unless named."""
        targets = self._targets(sysids, joining=True)
        await self.preflight_all(targets)
        return await actions.arm_all(self._link, targets)

    # ---------------------------------------------------------------- pre-flight
    @property
    def preflight(self) -> PreflightReport:
        return self._report

    def _set_report(self, report: PreflightReport) -> None:
        self._report = report
        self._loop.preflight = report  # the snapshots carry it to the console

    async def preflight_all(self, sysids: Sequence[int] | None = None) -> PreflightReport:
        """Read, set and check every vehicle's failsafe parameters and upload the scenario's
        geofence into it (gcs.loop.preflight_io); the verdicts replace earlier ones."""
        if self._policy is None:
            return self._report
        targets = self._targets(sysids)
        fresh = await check_all(self._link, targets, self._loop.environment, self._policy)
        kept = tuple(v for v in self._report.verdicts if v.sysid not in targets)
        self._set_report(PreflightReport(tuple(sorted(kept + fresh.verdicts, key=lambda v: v.sysid)),
                                         self._report.override))
        return self._report

    async def _ensure_preflight(self, targets: list[int]) -> None:
        unchecked = [s for s in targets if self._report.verdict(s) is None]
        if unchecked and self._policy is not None:
            await self.preflight_all(unchecked)

    async def override_preflight(self, *, confirm: bool) -> GroupResult:
        """Let the swarm start although a vehicle would not fail safe (the operator confirmed)."""
        if not confirm:
            raise PermissionError("override_preflight starts vehicles that may not fail safe: confirm=True")
        self._set_report(PreflightReport(self._report.verdicts, override=True))
        rows = tuple(ActionRow(v.sysid, True, "overridden", v.reason) for v in self._report.refused())
        return GroupResult("preflight override", rows)

    def _preflight_refusal(self, action: str, targets: list[int]) -> GroupResult | None:
        if self._policy is None or self._report.override:
            return None
        bad = {v.sysid: v for v in self._report.refused(targets)}
        if not bad:
            return None
        line = self._report.describe(targets)
        return GroupResult(action, tuple(
            ActionRow(s, False, "preflight", bad[s].reason if s in bad else line) for s in targets))

    async def takeoff_all(self, alt_m: float, *, separation_m: float = 1.0, sysids: Sequence[int] | None = None,
                          timeout_s: float = 60.0) -> GroupResult:
        """Pre-flight the targets never checked (arm_all checks the others: the fence goes into the
        vehicles before they leave the ground), then NAV_TAKEOFF each to its own height. Excluded
        vehicles are left out unless named."""
        targets = self._targets(sysids, joining=True)
        await self._ensure_preflight(targets)
        return await actions.takeoff_all(self._link, targets, alt_m, separation_m=separation_m, timeout_s=timeout_s)

    async def start_swarm(self, sysids: Sequence[int] | None = None) -> GroupResult:
        """Stream hold setpoints, switch to OFFBOARD, and hand the vehicles that made it to the
        swarm. Vehicles already in the swarm stay in it; excluded ones are left out unless named.
        Refused as a whole (every row says why) when a vehicle would not fail safe, unless the
        operator overrode the pre-flight check."""
        targets = self._targets(sysids, joining=True)
        await self._ensure_preflight(targets)
        refusal = self._preflight_refusal("offboard", targets)
        if refusal is not None:
            return refusal
        result = await actions.start_offboard(self._link, targets)
        self._loop.include(result.succeeded)
        self._loop.add_to_swarm(result.succeeded)
        return result

    @property
    def excluded(self) -> frozenset[int]:
        """Vehicles out of the swarm by ``leave_swarm`` until ``rejoin_swarm``."""
        return self._loop.excluded

    async def leave_swarm(self, sysids: Sequence[int]) -> GroupResult:
        """Take these vehicles out of the swarm, and keep them out (a fleet-wide start skips them)
        until ``rejoin_swarm``: from the next tick they are nobody's neighbour and get no Couzin
        setpoints, and PX4 Hold keeps each where it is. Each row is the HOLD's COMMAND_ACK."""
        targets = self._targets(sysids)
        self._loop.exclude(targets)
        return await actions.leave_swarm(self._link, targets)

    async def rejoin_swarm(self, sysids: Sequence[int]) -> GroupResult:
        """Put excluded vehicles back: OFFBOARD again (stream first, COMMAND_ACK, HEARTBEAT), then
        agents of the swarm from the next tick. A vehicle that does not make it stays excluded.
        The pre-flight check runs first, as for a start: a vehicle that would not fail safe (its
        parameters changed while it was out, or it rebooted) is refused unless overridden."""
        targets = self._targets(sysids)
        await self.preflight_all(targets)
        refusal = self._preflight_refusal("rejoin", targets)
        if refusal is not None:
            return refusal
        result = await actions.rejoin_swarm(self._link, targets)
        self._loop.include(result.succeeded)
        self._loop.add_to_swarm(result.succeeded)
        return result

    def stop_swarm(self) -> None:
        """Leave OFFBOARD as it is but hold every vehicle still (zero velocity setpoints)."""
        self._loop.remove_from_swarm()

    async def hold_all(self, sysids: Sequence[int] | None = None) -> GroupResult:
        targets = self._targets(sysids)
        self._loop.remove_from_swarm(targets)
        return await actions.hold_all(self._link, targets)

    async def land_all(self, sysids: Sequence[int] | None = None, *, wait: bool = False,
                       timeout_s: float = 120.0) -> GroupResult:
        targets = self._targets(sysids)
        self._loop.remove_from_swarm(targets)
        result = await actions.land_all(self._link, targets)
        if wait:
            landed = await actions.wait_landed(self._link, result.succeeded, timeout_s=timeout_s)
            rows = {r.sysid: r for r in result.rows} | {r.sysid: r for r in landed.rows}
            result = GroupResult("land+disarm", tuple(rows[s] for s in targets))
        return result

    async def rtl_all(self, sysids: Sequence[int] | None = None) -> GroupResult:
        targets = self._targets(sysids)
        self._loop.remove_from_swarm(targets)
        return await actions.rtl_all(self._link, targets)

    async def kill_all(self, *, confirm: bool, sysids: Sequence[int] | None = None,
                       method: str = KillMethod.FORCE_DISARM) -> GroupResult:
        targets = self._targets(sysids)
        if confirm:
            self._loop.remove_from_swarm(targets)
        return await actions.kill_all(self._link, targets, confirm=confirm, method=method)

    async def set_param_all(self, name: str, value: float, sysids: Sequence[int] | None = None, *,
                            rounds: int = 3) -> GroupResult:
        """PARAM_SET on every target, each verified by reading it back; failures retried."""
        return await self.set_params_all({name: value}, sysids, rounds=rounds)

    async def set_params_all(self, values: Mapping[str, float], sysids: Sequence[int] | None = None, *,
                             rounds: int = 3) -> GroupResult:
        """Several parameters at once (gcs.loop.batch.set_params): per-vehicle report, read back,
        ``rounds`` tries for the vehicles that failed only."""
        return await batch.set_params(self._link, self._targets(sysids), dict(values), rounds=rounds)

    async def upload_all(self, kind: str, items: Sequence[MissionItem] | Mapping[int, Sequence[MissionItem]],
                         sysids: Sequence[int] | None = None, *, rounds: int = 3) -> GroupResult:
        """Upload a mission, fence or rally plan (``kind``) to every target, read each back and
        retry the failures only (gcs.loop.batch.upload_plans)."""
        try:
            mission_type = {"mission": MavMissionType.MISSION, "fence": MavMissionType.FENCE,
                            "rally": MavMissionType.RALLY}[kind]
        except KeyError:
            raise ValueError(f"upload_all: kind must be mission, fence or rally, got {kind!r}") from None
        targets = self._targets(sysids) if not isinstance(items, Mapping) or sysids is not None else \
            [int(s) for s in items]
        return await batch.upload_plans(self._link, targets, mission_type, items, rounds=rounds)

    # ---------------------------------------------------------------- waves
    @property
    def waves(self) -> WaveProgress | None:
        """The last wave action's progress (None: none yet)."""
        return self._waves

    def _wave_progress(self, progress: WaveProgress) -> None:
        self._waves = progress
        self._loop.waves = progress  # the snapshots carry it to the console

    async def land_waves(self, plan: WavePlan, spacing: Spacing = Spacing()) -> GroupResult:
        """Land wave after wave (``plan``: one group or altitude layer each, gcs.loop.waves): each
        wave leaves the swarm and gets LAND (ACK and AUTO_LAND proven per vehicle), then the next
        waits for the spacing (default: until the wave is on the ground and disarmed)."""
        return await self._run_waves("land", plan, spacing, self.land_all)

    async def rtl_waves(self, plan: WavePlan, spacing: Spacing = Spacing()) -> GroupResult:
        """RTL wave after wave, as ``land_waves`` (a time or distance spacing suits RTL best)."""
        return await self._run_waves("rtl", plan, spacing, self.rtl_all)

    async def abort_waves(self) -> GroupResult:
        """Send no further wave of the running wave action (the waves already sent fly on)."""
        self._waves_abort.set()
        running = self._waves
        pending = [s for w in running.waves if w.state == "pending" for s in w.sysids] if running else []
        return GroupResult("abort waves", tuple(ActionRow(s, True, "aborted", "not sent") for s in pending))

    async def _run_waves(self, action: str, plan: WavePlan, spacing: Spacing, send) -> GroupResult:
        if self._waves is not None and not self._waves.finished:
            raise RuntimeError(f"{self._waves.action} waves are still running: abort them first")
        self._waves_abort = asyncio.Event()

        def position(sysid: int) -> tuple[float, float, float] | None:
            rec = self._link.record(sysid)
            if rec is None or not all(math.isfinite(float(x)) for x in rec.pos_local):
                return None
            return tuple(float(x) for x in rec.pos_local)  # type: ignore[return-value]

        progress = await run_waves(action, plan, send, spacing, clock=self._link.clock, abort=self._waves_abort,
                                   wait_state=self._link.wait_for_state, position=position, landed=LANDED.holds,
                                   on_progress=self._wave_progress)
        return progress.result()

    # the link itself, for the scenario runner and tests only (the console must not use it)
    @property
    def link(self) -> Link:
        return self._link

    @property
    def loop(self) -> SwarmLoop:
        return self._loop
