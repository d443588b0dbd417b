"""The all-day run behind ``swarmgcs soak``: does a GCS that runs for hours stay as it started?

``run_soak`` flies ``n`` simulated vehicles (worker processes, the last one alone so it can be
killed by itself) in lockstep with the GCS (gcs.loop.lockstep: every tick on its period however
loaded the box, so what the figures show is the GCS, not the box) through the console's own
port (``gcs.console.port.GcsPort``, headless: a reader polls its snapshots and drains its events
as the console's refresh does). The swarm mills (the chaos suite's Couzin parameters: a wide zone
of attraction, a narrow one of orientation), the pulse operator pushes it north and back south
once a cycle, and once in every report period (a simulated hour by default) the last vehicle is
SIGKILLed, restarted, armed, taken off and put back in the swarm.

Each report period gives one row (``SoakRow``): the GCS process's resident memory and open
descriptors at its end, the ticks per simulated second, late ticks (the loop's own count), lost
ticks (ticks the period's simulated time should have had and did not), vehicles unaccounted for
at its end (not heard within ``lost_after_s``, or not back in the swarm), the 99th percentile of
the tick's wall time (telemetry read to setpoints sent: what a vehicle waits for its answer
beyond the period) and the size of the tlogs. ``write_report`` puts them in ``DIR/soak.json``
(``{"hours": [...]}``, plus what the run was) and returns the table ``swarmgcs soak`` prints.
Nothing here asserts: tests/chaos/test_soak.py and the command read the rows.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import logging
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gcs.chaos.procs import ChildProcess
from gcs.chaos.rig import ALT_M, PARAMS, Rig, chaos_environment, fixed_lockstep_address, gcs_config, workers_for
from gcs.console.port import GcsPort
from gcs.console.port_api import PortStatus
from gcs.console.port_config import GcsPortConfig, SourceTap
from gcs.link.config import LinkOptions
from gcs.loop.ticklog import tick_log_files
from gcs.types import ControllerPair, SwarmView, Tuning
from px4_contract.port_blocks import acquire_port_block
from vr_input.scripted import AXES, Pulse, PulseOperator

__all__ = ["COLUMNS", "CyclingPulse", "SoakConfig", "SoakRow", "run_soak", "table", "write_report"]

log = logging.getLogger(__name__)

COLUMNS = ("hour", "rss_mb", "open_fds", "tick_hz", "late_ticks", "lost_ticks", "unaccounted", "latency_ms_p99",
           "tlog_mb")
SOAK_TUNING = Tuning(0.5, 1.0, 0.5)
REJOIN_GRACE_S = 1.0  # simulated seconds a row waits for the restarted vehicle's membership to show


@dataclass(frozen=True, slots=True)
class SoakConfig:
    sim_hours: float = 8.0  # simulated hours in all
    hour_s: float = 3600.0  # simulated seconds per report row (the suite's short soak: a minute)
    n: int = 16
    model: str = "point"
    speed_factor: float = 20.0  # the lockstep clock's ceiling; what the box allows is reported
    pulse_period_s: float = 60.0  # the operator pushes north and back once per this many seconds
    kill: bool = True  # kill and restart the last vehicle once per row, at the row's middle
    refresh_wall_s: float = 0.1  # the headless console's refresh
    offset: int | None = None  # port offset; None: a port block held for the run
    # the tlogs' segments and disk budget (gcs/link/tlog.py; None: one file per vehicle, kept whole)
    tlog_segment_mb: float | None = None
    tlog_budget_mb: float | None = None
    # the tick log's (gcs/loop/ticklog.py; None: one ticks.jsonl, kept whole)
    ticklog_segment_mb: float | None = None
    ticklog_budget_mb: float | None = None

    @property
    def rows(self) -> int:
        return max(1, math.ceil(self.sim_hours * 3600.0 / self.hour_s - 1e-9))


@dataclass
class SoakRow:
    hour: int  # 1-based report period
    rss_mb: float
    open_fds: int
    tick_hz: float  # ticks per simulated second over the period
    late_ticks: int
    lost_ticks: int
    unaccounted: int
    latency_ms_p99: float
    tlog_mb: float
    ticks_mb: float = 0.0  # the tick log (ticks.jsonl and its segments) on disk
    tlog_segments_deleted: int = 0  # so far, under the tlog budget
    ticklog_segments_deleted: int = 0  # so far, under the tick log's budget
    sim_s: float = 0.0  # simulated seconds the period covered
    wall_s: float = 0.0
    killed: bool = False  # the last vehicle was killed and restarted in this period
    rejoined: bool = False  # ... and was back in the swarm at the period's end
    lost_events: int = 0  # link LOST events in the period (the killed vehicle's is expected)
    offboard_lost: int = 0


class CyclingPulse:
    """The pulse operator, once per ``period_s`` of loop time: a push north of ``amplitude_m``
    for ``width_s``, then the same south half a period later, so the swarm comes back. A fresh
    ``PulseOperator`` each cycle (its pulse remembers where the swarm was when it began)."""

    name = "pulse"

    def __init__(self, period_s: float = 60.0, amplitude_m: float = 5.0, width_s: float = 8.0) -> None:
        self.period_s, self.amplitude_m, self.width_s = period_s, amplitude_m, width_s
        self.t0_s: float | None = None
        self.cycles = 0
        self._cycle = -1
        self._op: PulseOperator | None = None

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        if self.t0_s is None:
            self.t0_s = t_s
        k, local = divmod(t_s - self.t0_s, self.period_s)
        if int(k) != self._cycle:
            half = self.period_s / 2
            self._op = PulseOperator(AXES["north"], [Pulse(0.1 * half, self.width_s, self.amplitude_m),
                                                     Pulse(1.1 * half, self.width_s, -self.amplitude_m)])
            self._cycle = int(k)
            self.cycles += 1
        assert self._op is not None
        return self._op.sample(local, view)

    def close(self) -> None:
        pass


def _rss_mb() -> float:
    with open("/proc/self/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return math.nan


def _open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def _file_mb(path: Path) -> float:
    """The file's size; 0 when it is gone (the loop's thread renames and deletes segments while
    a row is measured)."""
    try:
        return path.stat().st_size / 1e6
    except FileNotFoundError:
        return 0.0


def _dir_mb(path: Path) -> float:
    return sum(_file_mb(p) for p in path.glob("*")) if path.is_dir() else 0.0


@dataclass
class _Period:
    """What the reader gathers over one report period."""

    t0_s: float
    tick0: int
    late0: int
    mark: int  # TickCosts count at the start
    wall0: float
    walls: list[np.ndarray] = field(default_factory=list)
    lost_events: int = 0
    offboard_lost: int = 0


class _Soak:
    def __init__(self, cfg: SoakConfig, out_dir: Path, offset: int) -> None:
        self.cfg = cfg
        self.out_dir = out_dir
        self.offset = offset
        self.rig = Rig(n=cfg.n, model=cfg.model, speed_factor=cfg.speed_factor, offset=offset,
                       link=LinkOptions(tlog_segment_mb=cfg.tlog_segment_mb, tlog_budget_mb=cfg.tlog_budget_mb))
        self.address = fixed_lockstep_address(offset)
        self.workers: list[ChildProcess] = workers_for(self.rig, offset, lockstep=self.address)
        self.victim = cfg.n
        self.rows: list[SoakRow] = []
        self.notes: list[str] = []
        self.source = CyclingPulse(cfg.pulse_period_s)
        gcs = gcs_config(self.rig, offset, out_dir=out_dir)
        gcs = dataclasses.replace(gcs, loop=dataclasses.replace(gcs.loop, log_segment_mb=cfg.ticklog_segment_mb,
                                                                log_budget_mb=cfg.ticklog_budget_mb))
        self.port = GcsPort(GcsPortConfig(
            gcs=gcs, params=PARAMS, environment=chaos_environment(), tuning=SOAK_TUNING,
            source=SourceTap(self.source, "pulse"), vehicles=None, expect_vehicles=cfg.n, vehicles_timeout_s=120.0,
            run_dir=out_dir, lockstep=self.address))

    # ---------------------------------------------------------------- the fleet
    async def act(self, verb: str, **kw: Any) -> bool:
        r = await self.port.act(verb, **kw)
        if not r.ok:
            self.notes.append(f"{verb}: {r.describe()}"[:300])
        return bool(r.ok)

    async def bring_up(self, sysids: list[int], alt_m: float) -> bool:
        if not await self.act("arm_all", sysids=sysids):
            return False
        if not await self.act("takeoff_all", alt_m=alt_m, separation_m=1.0, sysids=sysids):
            return False
        for _ in range(3):  # TEMPORARILY_REJECTED: not yet a second of setpoints (rig.bring_up)
            if await self.act("start_swarm", sysids=sysids):
                return True
        return False

    def heard(self, sysid: int) -> bool:
        snap = self.port.latest()
        if snap is None or sysid not in snap.fleet.sysid:
            return False
        k = snap.fleet.slot_of(sysid)
        return bool(snap.fleet.link_ok[k] and snap.fleet.aligned[k])

    def member(self, sysid: int) -> bool:
        snap = self.port.latest()
        if snap is None or sysid not in snap.fleet.sysid:
            return False
        return bool(snap.members[snap.fleet.slot_of(sysid)])

    async def until(self, pred: Any, wall_s: float) -> bool:
        """Poll ``pred`` at the console's refresh for at most ``wall_s`` (a wide "at all" bound)."""
        t_end = time.monotonic() + wall_s
        while time.monotonic() < t_end:
            if pred():
                return True
            await asyncio.sleep(self.cfg.refresh_wall_s)
        return bool(pred())

    async def kill_and_restart(self) -> bool:
        """SIGKILL the last vehicle's worker, wait until the GCS has lost it, start it again and
        put it back in the swarm above everyone (as the vehicle_kill fault does)."""
        w = self.workers[-1]
        w.kill()
        await w.stop()
        if not await self.until(lambda: not self.heard(self.victim), 60.0):
            self.notes.append("killed vehicle still heard")
        await w.start(timeout_s=120.0)
        if not await self.until(lambda: self.heard(self.victim), 120.0):
            self.notes.append("restarted vehicle not heard")
            return False
        return await self.bring_up([self.victim], ALT_M + self.cfg.n)

    async def _member_again(self, period: _Period) -> bool:
        """Is the restarted vehicle back in the swarm? start_swarm's result and the snapshot that
        shows the new member come by two channels, a tick apart: a row that ends as the restart
        returns waits for the snapshot, at most ``REJOIN_GRACE_S`` of simulated time (a row of 40 s
        read the victim as gone a tick too early, run 24; a vehicle that takes longer did not
        rejoin), reading the period's events meanwhile."""
        snap = self.port.latest()
        t_end_s = (snap.t_s if snap is not None else 0.0) + REJOIN_GRACE_S

        def settled() -> bool:
            self._read(period)
            now = self.port.latest()
            return self.member(self.victim) or (now is not None and now.t_s >= t_end_s)
        await self.until(settled, 10.0)  # the wall-time bound only guards a stalled port
        if self.member(self.victim):
            return True
        self.notes.append(f"restarted vehicle not in the swarm {REJOIN_GRACE_S:g} s after its start_swarm")
        return False

    # ---------------------------------------------------------------- the reader
    def _read(self, period: _Period) -> None:
        """Drain the port's events and the ticks' wall times since the last read (the ring holds
        an hour and a bit at 20 Hz: read it often, keep the period's)."""
        for e in self.port.drain_events():
            if e.kind == "lost":
                period.lost_events += 1
            elif e.kind == "offboard_lost":
                period.offboard_lost += 1
        costs = self.port.gcs.loop.tick_costs  # type: ignore[union-attr]
        count = costs.count
        if count > period.mark:
            wall, _cpu = costs.since(period.mark)
            period.walls.append(wall)
            period.mark = count

    def _row(self, hour: int, period: _Period, killed: bool, rejoined: bool) -> SoakRow:
        snap = self.port.latest()
        assert snap is not None
        loop = self.port.gcs.loop  # type: ignore[union-attr]
        sim_s = snap.t_s - period.t0_s
        ticks = snap.tick - period.tick0
        expected = round(sim_s * loop.rate_hz)
        walls = np.concatenate(period.walls) if period.walls else np.zeros(0)
        f = snap.fleet
        heard = set(f.sysid[f.link_ok].tolist())
        members = set(f.sysid[snap.members].tolist())
        unaccounted = sum(1 for s in range(1, self.cfg.n + 1) if s not in heard or s not in members)
        return SoakRow(
            hour=hour, rss_mb=round(_rss_mb(), 1), open_fds=_open_fds(),
            tick_hz=round(ticks / sim_s, 3) if sim_s > 0 else math.nan, late_ticks=loop.late_ticks - period.late0,
            lost_ticks=max(0, expected - ticks), unaccounted=unaccounted,
            latency_ms_p99=round(float(np.percentile(walls, 99)) * 1e3, 2) if walls.size else math.nan,
            tlog_mb=round(_dir_mb(self.out_dir / "tlogs"), 2),
            ticks_mb=round(sum(_file_mb(p) for p in tick_log_files(self.out_dir / "ticks.jsonl")), 2),
            tlog_segments_deleted=self._tlog_segments_deleted(),
            ticklog_segments_deleted=self._ticklog_segments_deleted(),
            sim_s=round(sim_s, 1),
            wall_s=round(time.monotonic() - period.wall0, 1), killed=killed, rejoined=rejoined,
            lost_events=period.lost_events, offboard_lost=period.offboard_lost)

    def _tlog_segments_deleted(self) -> int:
        tlog = self.port.gcs.link.tlog  # type: ignore[union-attr]
        return tlog.segments_deleted if tlog is not None else 0

    def _ticklog_segments_deleted(self) -> int:
        log = self.port.gcs.loop.tick_log  # type: ignore[union-attr]
        return log.segments_deleted if log is not None else 0

    def _period(self) -> _Period:
        snap = self.port.latest()
        assert snap is not None
        loop = self.port.gcs.loop  # type: ignore[union-attr]
        return _Period(snap.t_s, snap.tick, loop.late_ticks, loop.tick_costs.count, time.monotonic())

    # ---------------------------------------------------------------- the run
    async def run(self) -> None:
        cfg = self.cfg
        await asyncio.gather(*(w.start(timeout_s=120.0) for w in self.workers))
        try:
            self.port.start()
            await self.port.wait_ready(180.0)
            if not await self.bring_up(list(range(1, cfg.n + 1)), ALT_M):
                raise RuntimeError("bring-up failed: " + "; ".join(self.notes[-3:]))
            for hour in range(1, cfg.rows + 1):
                period = self._period()
                killed = rejoined = False
                kill_task: asyncio.Task[bool] | None = None
                while True:
                    await asyncio.sleep(cfg.refresh_wall_s)
                    if self.port.status != PortStatus.READY:
                        raise RuntimeError(f"the port stopped: {self.port.status} {self.port.status_detail}")
                    self._read(period)
                    snap = self.port.latest()
                    t = snap.t_s - period.t0_s if snap is not None else 0.0
                    if cfg.kill and kill_task is None and t >= cfg.hour_s / 2:
                        killed = True
                        kill_task = asyncio.ensure_future(self.kill_and_restart())
                    if t >= cfg.hour_s and (kill_task is None or kill_task.done()):
                        break
                if kill_task is not None:
                    rejoined = bool(kill_task.result()) and await self._member_again(period)
                row = self._row(hour, period, killed, rejoined)
                self.rows.append(row)
                log.info("soak row %s", asdict(row))
        finally:
            await self.port.aclose(60.0)
            await asyncio.gather(*(w.stop() for w in self.workers))


async def run_soak(cfg: SoakConfig, out_dir: Path) -> dict[str, Any]:
    """Fly the soak and write ``out_dir/soak.json``; returns the report (errors in ``error``)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    block = None if cfg.offset is not None else await asyncio.to_thread(acquire_port_block)
    offset = cfg.offset if block is None else block.offset
    soak = _Soak(cfg, out_dir, int(offset))  # type: ignore[arg-type]
    t0 = time.monotonic()
    error = ""
    try:
        await soak.run()
    except (OSError, RuntimeError, TimeoutError) as exc:
        error = f"{type(exc).__name__}: {exc}"[:300]
        log.warning("soak: %s", error)
    finally:
        if block is not None:
            block.release()
    quit_result = soak.port.quit_result
    report = {
        "hours": [asdict(r) for r in soak.rows],
        "config": asdict(cfg), "wall_s": round(time.monotonic() - t0, 1),
        "loop_rate_hz": 1.0 / PARAMS.tau_s,
        "land_accepted": len(quit_result.succeeded) if quit_result is not None else 0,
        "pulse_cycles": soak.source.cycles, "notes": soak.notes[-20:], "error": error,
    }
    write_report(report, out_dir)
    return report


def write_report(report: dict[str, Any], out_dir: Path) -> str:
    """``out_dir/soak.json`` (written whole, then renamed) and the table of its rows."""
    tmp = out_dir / ".soak.json.part"
    tmp.write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    tmp.replace(out_dir / "soak.json")
    return table(report["hours"])


def table(rows: list[dict[str, Any]]) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(str(r[c]) for c in COLUMNS) + " |" for r in rows]
    return "\n".join(lines)
