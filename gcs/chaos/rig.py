"""The rig every fault flies: the fleet's worker processes, the GCS that flies them, bring-up and
landing, and the outcome each fault fills in.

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
import contextlib
import math
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gcs.chaos.procs import ChildProcess, vehicle_worker
from gcs.frames import GeoPoint
from gcs.link import LinkConfig
from gcs.link.config import LinkOptions
from gcs.link.transport import EndpointFactory, open_udp_endpoint
from gcs.loop import Gcs, GcsConfig, LoopConfig
from gcs.loop.lockstep import LockstepClock
from gcs.safety import SafetyConfig
from gcs.types import CouzinParams, Environment, Tuning
from px4_contract import DEFAULT_HOME
from px4_contract.port_blocks import BLOCK_VEHICLES
from px4_contract.ports import GCS_LOCAL_BASE

__all__ = ["ALT_M", "PARAMS", "REF", "TUNING", "FaultOutcome", "Rig", "bring_up", "chaos_environment",
           "fixed_lockstep_address", "gcs_config", "land", "lockstep_clock", "loop_failure", "open_gcs",
           "running_vehicles", "workers_for"]


REF = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m)
PARAMS = CouzinParams(r_r=1.0, dr_o=1.0, dr_a=14.0, speed_m_s=3.0)
TUNING = Tuning(0.0, 1.0, 0.5)
ALT_M = 8.0
# PX4 disarms a vehicle armed but not taken off within COM_DISARM_PRFLT (10 s, simulated): 16
# arms and 16 take-off commands at 4x on a loaded box can take longer than that, and a take-off
# then comes back DENIED. No fault here is about that timer: give the bring-up the most PX4 allows.
VEHICLE_PARAMS = {"COM_DISARM_PRFLT": 20.0}  # PX4's largest value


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
    # every fault flies in lockstep (gcs.loop.lockstep): the GCS's clock grants the vehicles their
    # time, so a starved process slows the flight instead of starving the vehicles' setpoints, and
    # the figures say what the fault did, not what the box's load did. speed_factor is then a cap.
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


def gcs_config(rig: Rig, offset: int, *, attempts: int = 6, signing: object | None = None,
            out_dir: Path | None = None, override_preflight: bool = False, preflight: bool = True) -> GcsConfig:
    link = LinkConfig(host="127.0.0.1", port_offset=offset, command_attempts=attempts,
                      signing=signing,  # type: ignore[arg-type]
                      tlog_dir=out_dir / "tlogs" if out_dir is not None else None,
                      **rig.link.config_kwargs())  # type: ignore[arg-type]
    safety = SafetyConfig() if rig.prediction else SafetyConfig(max_report_age_s=0.0, loss_time_s=0.0)
    loop = LoopConfig(log_path=out_dir / "ticks.jsonl" if out_dir is not None else None, safety=safety)
    return GcsConfig(link=link, loop=loop, reference=REF, speed_factor=rig.speed_factor,
                     override_preflight=override_preflight, **({} if preflight else {"preflight": None}))


def open_gcs(rig: Rig, offset: int, factory: EndpointFactory = open_udp_endpoint, *, attempts: int = 6,
          source: object | None = None, out_dir: Path | None = None, clock: LockstepClock | None = None,
          override_preflight: bool = False, preflight: bool = True) -> Gcs:
    return Gcs.open(gcs_config(rig, offset, attempts=attempts, out_dir=out_dir, override_preflight=override_preflight,
                            preflight=preflight), params=PARAMS,
                    environment=chaos_environment(), tuning=TUNING, source=source, endpoint_factory=factory,
                    clock=clock)


def workers_for(rig: Rig, offset: int, count: int | None = None,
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


@contextlib.asynccontextmanager
async def running_vehicles(rig: Rig, offset: int, count: int | None = None, clock: LockstepClock | None = None,
                           lockstep: tuple[str, int] | None = None) -> AsyncIterator[list[ChildProcess]]:
    """The fleet's worker processes, started (stepping on ``clock`` when given, or on whichever
    clock listens at ``lockstep``), stopped on the way out."""
    workers = workers_for(rig, offset, count, lockstep=clock.address if clock is not None else lockstep)
    await asyncio.gather(*(w.start() for w in workers))
    try:
        yield workers
    finally:
        await asyncio.gather(*(w.stop() for w in workers))


@contextlib.asynccontextmanager
async def lockstep_clock(rig: Rig, address: tuple[str, int] | None = None) -> AsyncIterator[LockstepClock | None]:
    """A started lockstep clock for the fault (None when ``rig.lockstep`` is off), on an
    ephemeral port or at ``address`` (a GCS that restarts binds the same one)."""
    if not rig.lockstep:
        yield None
        return
    host, port = address if address is not None else ("127.0.0.1", 0)
    async with LockstepClock(rig.speed_factor, host=host, port=port) as clock:
        yield clock


def fixed_lockstep_address(offset: int) -> tuple[str, int]:
    """A lockstep port that outlives one GCS: the block's last GCS-link port, which only a fleet
    of ``BLOCK_VEHICLES`` would bind (px4_contract.port_blocks)."""
    return "127.0.0.1", GCS_LOCAL_BASE + offset + BLOCK_VEHICLES - 1
