"""The fault runner: fly a fleet, inject one fault, record what happened.

Every fault flies ``n`` simulated vehicles (worker processes: instances 0..n/2-1, n/2..n-2, and the
last one alone so it can be killed by itself) sped up by ``speed_factor``, under one GCS, and
returns a :class:`FaultOutcome` with the same four figures:

* ``unaccounted``: vehicles not heard (no HEARTBEAT within 1.5 s) at the end of the fault phase;
* ``separation_breaches``: ticks in which two vehicles were closer than ``min_separation_m``;
* ``geofence_exits``: vehicles seen outside the GCS's geofence box at any tick;
* ``not_safe``: vehicles heard but neither flying with the swarm (OFFBOARD, member) nor in a
  safe mode (hold, land, RTL, or disarmed on the ground) at the end of the fault phase;

plus fault-specific figures in ``extra`` and ``ok`` (the fault's own pass criterion). Nothing here
asserts: the tests in ``tests/chaos`` and ``swarmgcs chaos`` read the outcome.
"""

from __future__ import annotations

import asyncio
import dataclasses
import contextlib
import logging
import math
import shutil
import tempfile
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gcs.chaos.hostile_peer import HostilePeer
from gcs.chaos.logcheck import check_ticks, check_tlog
from gcs.chaos.procs import ChildProcess, gcs_child, vehicle_worker
from gcs.chaos.pusher import FencePusher
from gcs.chaos.wire import (
    CommandSpyFactory,
    DelayEndpointFactory,
    DuplicateEndpointFactory,
    PositionTapFactory,
    ReorderEndpointFactory,
    SeededLossEndpointFactory,
)
from gcs.frames import GeoPoint
from gcs.link import EventKind, LinkConfig
from gcs.link.config import LinkOptions
from gcs.link.enums import MavLandedState
from gcs.link.transport import EndpointFactory, open_udp_endpoint
from gcs.loop import Gcs, GcsConfig, LoopConfig, LoopSnapshot
from gcs.loop.lockstep import LockstepClock
from gcs.safety import SafetyConfig
from gcs.types import (
    ControllerPair,
    CouzinParams,
    Environment,
    SwarmView,
    Tuning,
    idle_pose,
)
from px4_contract import DEFAULT_HOME, FlightMode, sitl_ports
from px4_contract.port_blocks import acquire_port_block

__all__ = ["FAULTS", "FaultOutcome", "Rig", "chaos_environment", "run_fault"]

log = logging.getLogger(__name__)

REF = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m)
PARAMS = CouzinParams(r_r=1.0, dr_o=1.0, dr_a=14.0, speed_m_s=3.0)
TUNING = Tuning(0.0, 1.0, 0.5)
ALT_M = 8.0
# PX4 disarms a vehicle armed but not taken off within COM_DISARM_PRFLT (10 s, simulated): 16
# arms and 16 take-off commands at 4x on a loaded box can take longer than that, and a take-off
# then comes back DENIED. No fault here is about that timer: give the bring-up the most PX4 allows.
VEHICLE_PARAMS = {"COM_DISARM_PRFLT": 20.0}  # PX4's largest value
SAFE_MODES = {int(FlightMode.AUTO_LOITER), int(FlightMode.AUTO_LAND), int(FlightMode.AUTO_RTL)}


def chaos_environment() -> Environment:
    return Environment(ground=True, ceiling_d_m=-80.0, min_separation_m=0.5,
                       geofence_min_ned=np.array([-150.0, -150.0, -80.0]),
                       geofence_max_ned=np.array([150.0, 150.0, 1.0]))


@dataclass(frozen=True, slots=True)
class Rig:
    n: int = 16
    model: str = "point"
    speed_factor: float = 4.0
    fly_s: float = 20.0  # simulated seconds of the fault phase
    offset: int | None = None  # port offset; None: a port block held while the fault runs
    spacing_m: float = 5.0
    seed: int = 11  # of the wire faults' random draws (loss, delay, duplicates, swaps)
    link: LinkOptions = LinkOptions()  # --gcs-link, --mav-sysid, --mav-compid
    prediction: bool = True  # False: the safety layer without dead reckoning or loss margin (F8's "before")
    # the loss and duplicate/reorder faults fly in lockstep (gcs.loop.lockstep): the GCS's clock grants the vehicles their
    # time, so a starved process slows the flight instead of starving the vehicles' setpoints, and
    # the figures say what the loss did, not what the box's load did. speed_factor is then a cap.
    lockstep: bool = True


@dataclass
class FaultOutcome:
    fault: str
    model: str
    n: int
    speed_factor: float
    flown_s: float = 0.0
    unaccounted: int = 0
    separation_breaches: int = 0
    min_separation_m: float = math.inf
    geofence_exits: int = 0
    not_safe: int = 0
    ok: bool = False
    extra: dict[str, object] = field(default_factory=dict)
    wall_s: float = 0.0
    error: str = ""

    def row(self) -> dict[str, object]:
        return {"fault": self.fault, "model": self.model, "n": self.n, "K": self.speed_factor,
                "flown_s": round(self.flown_s, 1), "unaccounted": self.unaccounted,
                "sep_breaches": self.separation_breaches, "min_sep_m": round(self.min_separation_m, 2),
                "fence_exits": self.geofence_exits, "not_safe": self.not_safe, "ok": self.ok,
                "extra": self.extra, "wall_s": round(self.wall_s, 1), "error": self.error}


class Recorder:
    """Tick listener: separation, geofence, membership share (hostile sysids left out).

    Separation is read from the GCS's view (the positions that got through, as old as the loss
    makes them) and, with a ``tap`` (:class:`PositionTapFactory` under the faults), from every
    report the vehicles sent: each vehicle's latest report carried to the tick at its reported
    velocity (10 Hz reports: under 0.1 s of dead reckoning), the *true* separation."""

    def __init__(self, env: Environment, ignore: set[int] | None = None, *,
                 tap: PositionTapFactory | None = None) -> None:
        self.env = env
        self.ignore = ignore or set()
        self.breaches = 0
        self.min_sep = math.inf
        self.tap = tap
        self.true_breaches = 0
        self.true_min_sep = math.inf
        self.outside: set[int] = set()
        self.member_share: list[float] = []
        self.member_s = 0.0  # simulated seconds of swarm ticks, weighted by the members' share
        self.swarm_s = 0.0  # simulated seconds of swarm ticks
        self._last_t: float | None = None
        self.snaps = 0
        self.enabled = True

    def __call__(self, snap: LoopSnapshot, _out: object) -> None:
        if not self.enabled:
            return
        self.snaps += 1
        f = snap.fleet
        keep = np.array([int(s) not in self.ignore for s in f.sysid], dtype=bool)
        pos = f.pos_ned[keep]
        ok = np.isfinite(pos).all(axis=1) & f.link_ok[keep]
        p = pos[ok]
        if len(p) > 1:
            d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
            d[np.diag_indices_from(d)] = np.inf
            m = float(d.min())
            self.min_sep = min(self.min_sep, m)
            if m < self.env.min_separation_m:
                self.breaches += 1
        if self.tap is not None:
            self._true_separation(f, keep & ok, snap.t_s)
        if self.env.has_geofence:
            lo, hi = self.env.geofence_min_ned, self.env.geofence_max_ned
            out = ((p < lo) | (p > hi)).any(axis=1)
            ids = f.sysid[keep][ok]
            self.outside.update(int(s) for s in ids[out])
        # each tick stands for the simulated time since the one before (a late tick for longer)
        dt = 0.0 if self._last_t is None else max(0.0, snap.t_s - self._last_t)
        self._last_t = snap.t_s
        if snap.swarm_running:
            in_set = keep & (snap.members | np.isin(f.sysid, snap.left))
            if in_set.any():
                share = float(snap.members[in_set].mean())
                self.member_share.append(share)
                self.member_s += share * dt
                self.swarm_s += dt

    def _true_separation(self, f: object, sel: np.ndarray, t_s: float) -> None:
        rows = []
        for k in np.flatnonzero(sel):
            got = self.tap.latest.get(int(f.sysid[k]))  # type: ignore[union-attr, attr-defined]
            if got is None:
                continue
            t_got, local, vel = got
            offset = f.pos_ned[k] - f.pos_local_ned[k]  # type: ignore[attr-defined]
            rows.append(np.asarray(local) + np.asarray(vel) * max(0.0, t_s - t_got) + offset)
        if len(rows) > 1:
            p = np.array(rows)
            d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
            d[np.diag_indices_from(d)] = np.inf
            m = float(d.min())
            self.true_min_sep = min(self.true_min_sep, m)
            if m < self.env.min_separation_m:
                self.true_breaches += 1

    def member_time_share(self) -> float | None:
        """The members' share of the swarm's simulated flying time (1: everyone, all along)."""
        return self.member_s / self.swarm_s if self.swarm_s > 0 else None


async def settle(gcs: Gcs, timeout_s: float = 3.0) -> None:
    """Give every vehicle up to ``timeout_s`` (simulated) to be heard again: under heavy loss a
    vehicle may read as lost for a moment; "unaccounted" means it did not come back."""
    lost_after = gcs.link.config.lost_after_s
    for s in (int(x) for x in gcs.fleet().sysid):
        await gcs.link.wait_for_state(s, lambda r: gcs.clock.now() - r.last_heartbeat_s < lost_after, timeout_s)


def classify(gcs: Gcs, ignore: set[int] | None = None) -> dict[str, list[int]]:
    """Each vehicle's state now: flying (with the swarm), safe, unaccounted or not_safe."""
    ignore = ignore or set()
    snap = gcs.snapshot()
    f = gcs.fleet()
    members = set()
    if snap is not None:
        members = {int(s) for s, m in zip(snap.fleet.sysid, snap.members, strict=True) if m}
    out: dict[str, list[int]] = {"flying": [], "safe": [], "unaccounted": [], "not_safe": []}
    for k, s in enumerate(int(x) for x in f.sysid):
        if s in ignore:
            continue
        if not f.link_ok[k]:
            out["unaccounted"].append(s)
        elif f.in_offboard[k] and s in members:
            out["flying"].append(s)
        elif int(f.custom_mode[k]) in SAFE_MODES or (not f.armed[k] and f.landed_state[k] in
                                                       (MavLandedState.ON_GROUND, MavLandedState.UNDEFINED)):
            out["safe"].append(s)
        else:
            out["not_safe"].append(s)
    return out


def _config(rig: Rig, offset: int, *, attempts: int = 6, signing: object | None = None,
            out_dir: Path | None = None, override_preflight: bool = False, preflight: bool = True) -> GcsConfig:
    link = LinkConfig(host="127.0.0.1", port_offset=offset, command_attempts=attempts,
                      signing=signing,  # type: ignore[arg-type]
                      tlog_dir=out_dir / "tlogs" if out_dir is not None else None,
                      **rig.link.config_kwargs())  # type: ignore[arg-type]
    safety = SafetyConfig() if rig.prediction else SafetyConfig(max_report_age_s=0.0, loss_time_s=0.0)
    loop = LoopConfig(log_path=out_dir / "ticks.jsonl" if out_dir is not None else None, safety=safety)
    return GcsConfig(link=link, loop=loop, reference=REF, speed_factor=rig.speed_factor,
                     override_preflight=override_preflight, **({} if preflight else {"preflight": None}))


def _open(rig: Rig, offset: int, factory: EndpointFactory = open_udp_endpoint, *, attempts: int = 6,
          source: object | None = None, out_dir: Path | None = None, clock: LockstepClock | None = None,
          override_preflight: bool = False, preflight: bool = True) -> Gcs:
    return Gcs.open(_config(rig, offset, attempts=attempts, out_dir=out_dir, override_preflight=override_preflight,
                            preflight=preflight), params=PARAMS,
                    environment=chaos_environment(), tuning=TUNING, source=source, endpoint_factory=factory,
                    clock=clock)


def _workers(rig: Rig, offset: int, count: int | None = None,
             lockstep: tuple[str, int] | None = None) -> list[ChildProcess]:
    n = rig.n if count is None else count
    home = (REF.lat_deg, REF.lon_deg, REF.alt_m)
    groups = [list(range(max(1, (n - 1) // 2))), list(range(max(1, (n - 1) // 2), n - 1)), [n - 1]]
    return [vehicle_worker(rig.n, g, offset=offset, speed_factor=rig.speed_factor, model=rig.model, home=home,
                           spacing_m=rig.spacing_m, params=VEHICLE_PARAMS, lockstep=lockstep) for g in groups if g]


async def bring_up(gcs: Gcs, sysids: list[int] | None, n: int) -> list[int]:
    got = await gcs.wait_for_vehicles(n, timeout_s=30.0)
    targets = sysids or got
    # the pre-flight check (parameters, fence upload) before arming: run by takeoff_all it comes
    # after the arm, and 16 fence uploads on a loaded box outlast COM_DISARM_PRFLT (take-off DENIED)
    await gcs.preflight_all(targets)
    for step in (lambda: gcs.arm_all(targets), lambda: gcs.takeoff_all(ALT_M, separation_m=1.0, sysids=targets)):
        result = await step()
        if not result.ok:
            raise RuntimeError(result.describe())
    result = await gcs.start_swarm(targets)
    for _ in range(3):
        # TEMPORARILY_REJECTED: the vehicle has not yet seen a second of setpoints. On the wall clock
        # a starved GCS (a loaded box) makes that second late; the stream goes on, so ask again.
        again = [r.sysid for r in result.rows if not r.ok and "TEMPORARILY_REJECTED" in f"{r.outcome} {r.detail}"]
        if result.ok or len(again) < sum(1 for r in result.rows if not r.ok):
            break
        result = await gcs.start_swarm(again)
    if not result.ok:
        raise RuntimeError(result.describe())
    return targets


async def land(gcs: Gcs, sysids: list[int] | None = None) -> int:
    r = await gcs.land_all(sysids, wait=True, timeout_s=90.0)
    return len(r.succeeded)


def loop_failure(gcs: Gcs) -> str:
    """Why the loop task ended, if it did (it must run for as long as the GCS is open)."""
    task = getattr(gcs, "_loop_task", None)
    if task is None or not task.done():
        return ""
    exc = None if task.cancelled() else task.exception()
    return f"loop task ended: {exc!r}"[:300]


def _fill(o: FaultOutcome, rec: Recorder, state: dict[str, list[int]]) -> None:
    o.unaccounted = len(state["unaccounted"])
    o.not_safe = len(state["not_safe"])
    o.separation_breaches = rec.breaches
    o.min_separation_m = rec.min_sep
    o.geofence_exits = len(rec.outside)
    share = rec.member_time_share()
    o.extra["member_share"] = round(share, 3) if share is not None else None
    if rec.tap is not None:
        o.extra["true_sep_breaches"] = rec.true_breaches
        o.extra["true_min_sep_m"] = round(rec.true_min_sep, 2)


# --------------------------------------------------------------------------- wire faults
async def _wire_fault(o: FaultOutcome, rig: Rig, offset: int, factory: EndpointFactory, attempts: int,
                      stats: Callable[[], dict[str, object]], fault_on: Callable[[bool], None] | None = None,
                      tap: PositionTapFactory | None = None, clock: LockstepClock | None = None) -> None:
    """Fly ``rig`` through a wire fault. With ``fault_on`` the fault is switched on for the fault
    phase only (bring-up and landing on a clean wire); without it, it is on throughout. ``tap``:
    a :class:`PositionTapFactory` under the fault, for the true separation; ``clock``: a started
    lockstep clock the vehicles step on."""
    workers = _workers(rig, offset, lockstep=clock.address if clock is not None else None)
    await asyncio.gather(*(w.start() for w in workers))
    try:
        async with _open(rig, offset, factory, attempts=attempts, clock=clock) as gcs:
            if tap is not None:
                tap.now = gcs.clock.now
            rec = Recorder(chaos_environment(), tap=tap)
            sysids = await bring_up(gcs, None, rig.n)
            gcs.loop.tick_listeners.append(rec)
            since = gcs.link.events_total
            if fault_on is not None:
                fault_on(True)
            t0 = gcs.clock.now()
            await gcs.clock.sleep(rig.fly_s)
            o.flown_s = gcs.clock.now() - t0
            rec.enabled = False
            loss = gcs.fleet().packet_loss  # the link's recent window: the fault phase's loss
            o.extra["measured_loss"] = round(float(np.nanmean(loss)), 3) if len(loss) else None
            if fault_on is not None:
                fault_on(False)
            await settle(gcs)
            state = classify(gcs)
            _fill(o, rec, state)
            events = gcs.events(since)[0]
            o.extra["offboard_lost"] = sum(1 for e in events if e.kind == EventKind.OFFBOARD_LOST)
            o.extra["lost_events"] = sum(1 for e in events if e.kind == EventKind.LOST)
            texts = sorted({e.detail for e in events if e.kind == EventKind.STATUSTEXT})
            if texts:
                o.extra["statustext"] = texts[:4]
            o.extra["late_ticks"] = gcs.loop.late_ticks
            o.extra["offboard_timer_late"] = gcs.link.offboard_late
            if clock is not None:
                o.extra["lockstep_speed_factor"] = round(clock.achieved_speed_factor(), 2)
            o.extra.update(stats())
            o.extra["landed"] = await land(gcs, sysids)
            o.ok = (len(state["flying"]) == rig.n and o.separation_breaches == 0 and o.geofence_exits == 0
                    and o.extra["landed"] == rig.n)
    finally:
        await asyncio.gather(*(w.stop() for w in workers))


@contextlib.asynccontextmanager
async def _lockstep(rig: Rig) -> AsyncIterator[LockstepClock | None]:
    """A started lockstep clock for the fault (None when ``rig.lockstep`` is off)."""
    if not rig.lockstep:
        yield None
        return
    async with LockstepClock(rig.speed_factor) as clock:
        yield clock


def _loss(p: float) -> Callable[[FaultOutcome, Rig, int], Awaitable[None]]:
    """``p`` loss each way while the swarm flies (seeded per vehicle and direction: the k-th
    datagram to or from a vehicle has the same fate in every run); bring-up and landing on a
    clean wire, so a command that 10 tries did not get through is not what fails the fault."""
    async def run(o: FaultOutcome, rig: Rig, offset: int) -> None:
        tap = PositionTapFactory()
        lossy = SeededLossEndpointFactory(0.0, 0.0, seed=rig.seed, inner=tap)

        def fault_on(on: bool) -> None:
            lossy.loss_rx = lossy.loss_tx = p if on else 0.0
        async with _lockstep(rig) as clock:
            await _wire_fault(o, rig, offset, lossy, 6 if p < 0.25 else 10,
                              lambda: {"dropped": lossy.dropped_rx + lossy.dropped_tx, "seed": rig.seed}, fault_on,
                              tap, clock)
    return run


async def _delay(o: FaultOutcome, rig: Rig, offset: int) -> None:
    # 100 ms +- 50 ms each way (simulated), i.e. a 200 ms mean round trip
    k = rig.speed_factor
    f = DelayEndpointFactory(0.10 / k, 0.05 / k, seed=rig.seed + 5)
    await _wire_fault(o, rig, offset, f, 6, lambda: {"delay_ms": 100, "jitter_ms": 50, "delayed": f.delayed})


async def _dup_reorder(o: FaultOutcome, rig: Rig, offset: int) -> None:
    # in lockstep too (duplicates know no time; a held datagram goes out after the next one, or
    # after at most 50 ms of simulated time: the wall-clock hold is 50 ms / K, and lockstep never
    # runs faster than K)
    dup = DuplicateEndpointFactory(0.2, seed=rig.seed + 3)
    f = ReorderEndpointFactory(0.2, max_hold_s=0.05 / rig.speed_factor, seed=rig.seed + 4, inner=dup)
    async with _lockstep(rig) as clock:
        await _wire_fault(o, rig, offset, f, 6, lambda: {"duplicated": dup.duplicated, "reordered": f.reordered},
                          clock=clock)


# --------------------------------------------------------------------------- process faults
async def _vehicle_kill(o: FaultOutcome, rig: Rig, offset: int) -> None:
    workers = _workers(rig, offset)
    victim_worker = workers[-1]
    victim = rig.n
    await asyncio.gather(*(w.start() for w in workers))
    try:
        async with _open(rig, offset) as gcs:
            rec = Recorder(chaos_environment())
            gcs.loop.tick_listeners.append(rec)
            sysids = await bring_up(gcs, None, rig.n)
            t0 = gcs.clock.now()
            await gcs.clock.sleep(3.0)
            since = gcs.link.events_total
            victim_worker.kill()
            t_kill = gcs.clock.now()
            lost = await gcs.link.wait_for_event(lambda e: e.kind == EventKind.LOST and e.sysid == victim, 5.0,
                                                 since=since)
            o.extra["lost_after_s"] = round(lost.t_s - t_kill, 2)
            await gcs.clock.sleep(3.0)
            others_state = classify(gcs, ignore={victim})
            o.extra["others_flying_while_lost"] = len(others_state["flying"])
            await victim_worker.stop()
            since = gcs.link.events_total
            await victim_worker.start()
            await gcs.link.wait_for_event(lambda e: e.kind == EventKind.REGAINED and e.sysid == victim, 15.0,
                                          since=since)
            # it rejoins: arm, climb above everyone, OFFBOARD, back in the swarm
            r = await gcs.arm_all([victim])
            r2 = await gcs.takeoff_all(ALT_M + rig.n, sysids=[victim]) if r.ok else r
            r3 = await gcs.start_swarm([victim]) if r2.ok else r2
            o.extra["rejoin"] = r3.describe()
            await gcs.clock.sleep(5.0)
            o.flown_s = gcs.clock.now() - t0
            state = classify(gcs)
            rec.enabled = False
            _fill(o, rec, state)
            o.extra["rejoined"] = victim in state["flying"]
            o.extra["landed"] = await land(gcs, sysids)
            o.ok = (len(state["flying"]) == rig.n and o.extra["others_flying_while_lost"] == rig.n - 1
                    and o.separation_breaches == 0 and o.geofence_exits == 0)
    finally:
        await asyncio.gather(*(w.stop() for w in workers))


async def _gcs_kill(o: FaultOutcome, rig: Rig, offset: int) -> None:
    """A GCS child process flies the fleet and is SIGKILLed; the vehicles must fail safe (hold:
    COM_OBL_RC_ACT after COM_OF_LOSS_T); with no GCS running, the last vehicle is pushed east out
    of the fence the dead GCS uploaded before take-off and must stop itself (GF_ACTION: hold); a
    new GCS re-attaches without arming or taking off, and resumes the swarm (all but the pushed
    vehicle) on command."""
    workers = _workers(rig, offset)
    await asyncio.gather(*(w.start() for w in workers))
    logs = Path(tempfile.mkdtemp(prefix="swarmgcs-chaos-"))
    child = gcs_child({"n": rig.n, "model": rig.model, "speed_factor": rig.speed_factor, "offset": offset,
                       "fly_s": 3.0, "out_dir": str(logs), "link": dataclasses.asdict(rig.link)})
    try:
        await child.start(timeout_s=120.0)
        child.kill()
        t_kill = time.monotonic()
        await child.proc.wait()  # type: ignore[union-attr]
        tlogs = [check_tlog(p) for p in sorted((logs / "tlogs").glob("*.tlog"))]
        ticks = check_ticks(logs / "ticks.jsonl")
        o.extra["tlogs_intact"] = f"{sum(t.intact for t in tlogs)}/{len(tlogs)}"
        o.extra["tlog_records"] = sum(t.records for t in tlogs)
        o.extra["tlog_cut_bytes_max"] = max((t.tail_bytes for t in tlogs), default=0)
        o.extra["tick_lines"] = ticks.records
        o.extra["ticks_intact"] = ticks.intact
        victim = rig.n
        push = await FencePusher(victim, sitl_ports(victim - 1, offset=offset).api_remote, REF).push()
        fence_east = float(chaos_environment().geofence_max_ned[1])  # type: ignore[index]
        east = push.world_at_text_ned[1] if push.world_at_text_ned is not None else math.nan
        o.extra["fence_text"] = push.fence_text
        o.extra["fence_mode_after"] = push.mode_after
        o.extra["fence_east_at_action_m"] = round(east, 1)
        o.extra["fence_max_east_m"] = round(push.max_east_m, 1)
        # the last position heard before the STATUSTEXT is up to one GLOBAL_POSITION_INT period (0.2 s,
        # 2 m at 10 m/s) old: the vehicle acted within a few metres of its edge, not 150 m further
        o.extra["fence_acted"] = bool("geofence" in push.fence_text and push.stayed_out_of_offboard
                                      and fence_east - 3.0 < east < fence_east + 5.0
                                      and push.max_east_m < fence_east + 10.0)
        spy = CommandSpyFactory()
        async with _open(rig, offset, spy) as gcs:
            await gcs.wait_for_vehicles(rig.n, timeout_s=30.0)
            # wait (bounded) until every vehicle has left OFFBOARD by itself
            async def all_left_offboard() -> bool:
                for s in range(1, rig.n + 1):
                    if not await gcs.link.wait_for_state(
                            s, lambda r: r.flight_mode is not None and r.flight_mode != FlightMode.OFFBOARD
                            and r.last_heartbeat_s > -math.inf, 10.0):
                        return False
                return True
            left = await all_left_offboard()
            for s_ in range(1, rig.n + 1):  # positions too (a re-attached link hears them a little later)
                await gcs.link.wait_for_state(s_, lambda r: bool(np.isfinite(r.pos_local_ned).all()), 5.0)
            o.extra["failsafe_seen_after_wall_s"] = round(time.monotonic() - t_kill, 2)
            state = classify(gcs)
            f = gcs.fleet()
            o.extra["all_left_offboard"] = left
            o.extra["modes_after_kill"] = sorted({f.mode_name(k) for k in range(f.n)})
            o.extra["armed_after_kill"] = int(f.armed.sum())
            o.extra["airborne_after_kill"] = int((f.pos_ned[:, 2] < -2.0).sum())
            o.unaccounted = len(state["unaccounted"])
            o.not_safe = len(state["not_safe"])
            rec = Recorder(chaos_environment(), ignore={victim})  # the pushed one is outside on purpose
            gcs.loop.tick_listeners.append(rec)
            r = await gcs.start_swarm([s for s in range(1, rig.n + 1) if s != victim])
            o.extra["resume"] = r.describe()
            t0 = gcs.clock.now()
            await gcs.clock.sleep(rig.fly_s / 2)
            o.flown_s = gcs.clock.now() - t0
            after = classify(gcs)
            rec.enabled = False
            o.separation_breaches, o.min_separation_m = rec.breaches, rec.min_sep
            o.geofence_exits = len(rec.outside)
            o.extra["flying_after_resume"] = len(after["flying"])
            o.extra["arm_cmds_sent"] = spy.sent(400)
            o.extra["takeoff_cmds_sent"] = spy.sent(22)
            o.extra["landed"] = await land(gcs)
            o.ok = (left and o.not_safe == 0 and o.unaccounted == 0 and o.extra["armed_after_kill"] == rig.n
                    and o.extra["airborne_after_kill"] == rig.n and o.extra["flying_after_resume"] == rig.n - 1
                    and o.extra["fence_acted"] and spy.sent(400) == 0 and spy.sent(22) == 0 and o.separation_breaches == 0
                    and ticks.intact and all(t.intact for t in tlogs) and len(tlogs) == rig.n)
    finally:
        child.kill()
        await child.stop()
        await asyncio.gather(*(w.stop() for w in workers))
        shutil.rmtree(logs, ignore_errors=True)


# --------------------------------------------------------------------------- operator fault
class FlakyHand:
    """A right hand through the shared clutch/fade code (``vr_input.fading.HandFader``) whose
    tracking drops out between ``drop_s`` and ``back_s`` (loop clock). The plane stands
    ``offset_m`` north of the swarm's centroid at the first sample, normal pointing north."""

    def __init__(self, drop_s: float, back_s: float, *, offset_m: float = 12.0) -> None:
        from vr_input.calibration import Calibration
        from vr_input.fading import HandFader
        self.calibration = Calibration(scale=1.0)
        self.fader = HandFader()
        self.drop_s, self.back_s, self.offset_m = drop_s, back_s, offset_m
        self.anchor: np.ndarray | None = None
        z = self.calibration.direction_to_tracking(np.array([1.0, 0.0, 0.0]))
        x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1.0, 0.0, 0.0], z)
        x /= np.linalg.norm(x)
        self.rot = np.stack([x, np.cross(z, x), z], axis=1)
        self.weights: list[tuple[float, float]] = []

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        from vr_input.calibration import RawSample
        if self.anchor is None:
            self.anchor = np.asarray(view.pos_ned, float).mean(axis=0) + np.array([self.offset_m, 0.0, 0.0])
        tracked = not (self.drop_s <= t_s < self.back_s)
        raw = RawSample(np.zeros(3), self.rot, np.zeros(3), tracked, True, t_s)
        pose = self.fader.pose(t_s, raw, self.calibration, self.anchor, np.zeros(3))
        self.weights.append((t_s, pose.weight))
        return ControllerPair(idle_pose(t_s), pose)

    def close(self) -> None:
        pass


async def _vr_dropout(o: FaultOutcome, rig: Rig, offset: int) -> None:
    workers = _workers(rig, offset)
    await asyncio.gather(*(w.start() for w in workers))
    try:
        async with _open(rig, offset) as gcs:
            rec = Recorder(chaos_environment())
            gcs.loop.tick_listeners.append(rec)
            sysids = await bring_up(gcs, None, rig.n)
            t0 = gcs.clock.now()
            hand = FlakyHand(t0 + 5.0, t0 + 8.0)
            us: list[tuple[float, np.ndarray]] = []
            gcs.loop.tick_listeners.append(lambda snap, out: us.append((snap.t_s, np.array(snap.u_ned))))
            gcs.loop.tuning = Tuning(1.0, 0.2, 0.2)
            gcs.set_source(hand)
            await gcs.clock.sleep(12.0)
            o.flown_s = gcs.clock.now() - t0
            if loop_failure(gcs):
                o.extra["loop"] = loop_failure(gcs)
            state = classify(gcs)
            rec.enabled = False
            _fill(o, rec, state)
            tw = np.array([t for t, _ in hand.weights])
            w = np.array([x for _, x in hand.weights])
            rate = np.abs(np.diff(w)) / np.maximum(np.diff(tw), 1e-6) if len(w) > 1 else np.zeros(0)
            ts = np.array([t for t, _ in us])
            u = np.stack([x for _, x in us]) if us else np.zeros((0, rig.n, 3))
            du = np.linalg.norm(np.diff(u, axis=0), axis=2).max(axis=1) if len(u) > 1 else np.zeros(0)
            umax = float(np.linalg.norm(u, axis=2).max()) if len(u) else 0.0
            around = (ts[1:] >= t0 + 4.5) & (ts[1:] <= t0 + 9.5)
            dropped = (tw >= t0 + 6.0) & (tw < t0 + 8.0)
            fastest = 1.0 / min(hand.fader.settings.fade_in_s, hand.fader.settings.fade_out_s)
            o.extra["weight_min_during_drop"] = round(float(w[dropped].min()), 3) if dropped.any() else None
            o.extra["weight_after_return"] = round(float(w[-1]), 3) if len(w) else None
            o.extra["max_weight_rate_per_s"] = round(float(rate.max()), 2) if rate.size else None
            o.extra["weight_rate_bound_per_s"] = round(fastest, 2)
            o.extra["max_u_step_per_tick"] = round(float(du[around].max()), 3) if around.any() else None
            o.extra["max_u"] = round(umax, 3)
            o.extra["landed"] = await land(gcs, sysids)
            o.ok = (len(state["flying"]) == rig.n and rate.size > 0 and float(rate.max()) <= fastest * 1.001
                    and o.extra["weight_min_during_drop"] == 0.0 and o.extra["weight_after_return"] == 1.0
                    and o.separation_breaches == 0)
    finally:
        await asyncio.gather(*(w.stop() for w in workers))


# --------------------------------------------------------------------------- telemetry fault
async def _bad_telemetry(o: FaultOutcome, rig: Rig, offset: int) -> None:
    """n-1 real vehicles and one hostile peer (sysid n) that flies with them, then reports NaN,
    infinite and absurd telemetry for a few seconds each, then good numbers again."""
    n_real = rig.n - 1
    workers = _workers(rig, offset, count=n_real)
    hostile_id = rig.n
    await asyncio.gather(*(w.start() for w in workers))
    peer = HostilePeer(hostile_id, 14540 + offset, origin=REF, pos_ned=(60.0, 60.0, 0.0),
                       period_s=0.1 / rig.speed_factor)
    try:
        # the hostile peer is no PX4 (it answers no parameters and takes no fence): its pre-flight
        # refusal is overridden, as an operator would, so that it can fly with the others
        async with _open(rig, offset, override_preflight=True) as gcs:
            await peer.start()
            rec = Recorder(chaos_environment(), ignore={hostile_id})
            gcs.loop.tick_listeners.append(rec)
            phases: list[tuple[float, str]] = []
            fed_bad: list[str] = []
            bad_setpoints: list[int] = []
            reported: list[str] = []

            def watch(snap: LoopSnapshot, out: object) -> None:
                f = snap.fleet
                if hostile_id in f.sysid:
                    k = f.slot_of(hostile_id)
                    # (a tick within 0.3 s of a switch may still see good numbers already on their way)
                    settled = bool(phases) and snap.t_s - phases[-1][0] > 0.3
                    if peer.telemetry != "good" and settled and snap.members[k]:
                        fed_bad.append(peer.telemetry)
                for e in snap.events:
                    if e.sysid == hostile_id and str(e.kind) not in ("mode", "armed", "disarmed", "discovered",
                                                                     "aligned", "joined_swarm"):
                        reported.append(f"{e.kind}: {e.detail}")
                if not np.isfinite(snap.vel_sp_ned).all() or np.abs(snap.vel_sp_ned).max(initial=0.0) > 50:
                    bad_setpoints.append(snap.tick)
            gcs.loop.tick_listeners.append(watch)
            sysids = await bring_up(gcs, None, rig.n)
            t0 = gcs.clock.now()
            for kind in ("good", "nan", "inf", "absurd", "good"):
                peer.telemetry = kind
                phases.append((gcs.clock.now(), kind))
                await gcs.clock.sleep(3.0)
            o.flown_s = gcs.clock.now() - t0
            await settle(gcs)
            state = classify(gcs, ignore={hostile_id})
            rec.enabled = False
            _fill(o, rec, state)
            o.extra["member_ticks_while_bad"] = {k: fed_bad.count(k) for k in ("nan", "inf", "absurd")}
            o.extra["bad_setpoint_ticks"] = len(bad_setpoints)
            o.extra["hostile_reported"] = sorted(set(reported))[:6]
            o.extra["hostile_setpoints_finite"] = bool(np.isfinite(np.array(peer.setpoints or [(0, 0, 0)])).all())
            fleet = gcs.fleet()
            flag = getattr(fleet, "telemetry_ok", None)
            o.extra["fleet_shows_telemetry_ok"] = flag is not None
            o.extra["landed"] = await land(gcs, [s for s in sysids if s != hostile_id])
            o.ok = (not fed_bad and not bad_setpoints and len(state["flying"]) == n_real
                    and o.separation_breaches == 0 and any("telemetry" in r for r in reported))
    finally:
        peer.close()
        await asyncio.gather(*(w.stop() for w in workers))


FAULTS: dict[str, Callable[[FaultOutcome, Rig, int], Awaitable[None]]] = {
    "loss_0": _loss(0.0), "loss_10": _loss(0.1), "loss_20": _loss(0.2), "loss_30": _loss(0.3),
    "delay_jitter": _delay, "dup_reorder": _dup_reorder,
    "vehicle_kill": _vehicle_kill, "gcs_kill": _gcs_kill,
    "vr_dropout": _vr_dropout, "bad_telemetry": _bad_telemetry,
}


async def run_fault(name: str, rig: Rig = Rig()) -> FaultOutcome:
    """Fly ``rig`` through fault ``name`` and return the outcome (errors are recorded, not raised)."""
    o = FaultOutcome(name, rig.model, rig.n, rig.speed_factor)
    log.info("fault %s: %d %s vehicles, speed factor %g", name, rig.n, rig.model, rig.speed_factor)
    t0 = time.monotonic()
    for attempt in range(3):
        # a port block no other process on this machine holds (px4_contract.port_blocks); a bind
        # error can still come from someone who binds without the locks: the next block then
        block = None if rig.offset is not None else await asyncio.to_thread(acquire_port_block)
        offset = rig.offset + attempt * 100 if block is None else block.offset  # type: ignore[operator]
        try:
            await FAULTS[name](o, rig, offset)
            o.error = ""
            break
        except (OSError, RuntimeError, TimeoutError) as exc:
            o.error = f"{type(exc).__name__}: {exc}"
            if "bind" not in str(exc) and "in use" not in str(exc) and "exited" not in str(exc):
                break
        finally:
            if block is not None:
                block.release()
    o.wall_s = time.monotonic() - t0
    o.error = o.error[:300]
    if o.error:
        log.warning("fault %s: %s", name, o.error)
    log.info("fault %s: done in %.1f s wall", name, o.wall_s)
    return o
