"""Group actions: one command fanned out to many vehicles, a per-vehicle result table back.

Every action runs its per-vehicle parts concurrently in a ``TaskGroup`` and never stops at the
first failure: the caller gets a :class:`GroupResult` saying who acknowledged, who did not and
why. Nothing here knows Couzin; it drives a ``Link``.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass

from gcs.link import CommandOutcome, CommandResult, Link
from gcs.link.enums import MavLandedState, MavResult
from px4_contract import FlightMode

__all__ = ["ActionRow", "GroupResult", "KillMethod", "arm_all", "disarm_all", "hold_all", "kill_all", "land_all",
           "leave_swarm", "rejoin_swarm", "rtl_all", "start_offboard", "takeoff_all", "takeoff_altitudes",
           "wait_landed"]


@dataclass(frozen=True, slots=True)
class ActionRow:
    sysid: int
    ok: bool
    outcome: str  # CommandOutcome value, or "confirmed"/"not_confirmed" for state checks
    detail: str = ""
    attempts: int = 0


@dataclass(frozen=True, slots=True)
class GroupResult:
    action: str
    rows: tuple[ActionRow, ...]

    @property
    def ok(self) -> bool:
        return all(r.ok for r in self.rows) and bool(self.rows)

    @property
    def succeeded(self) -> list[int]:
        return [r.sysid for r in self.rows if r.ok]

    @property
    def failed(self) -> list[ActionRow]:
        return [r for r in self.rows if not r.ok]

    def describe(self) -> str:
        if not self.rows:
            return f"{self.action}: no vehicles"
        bad = "; ".join(f"sysid {r.sysid}: {r.outcome} {r.detail}".strip() for r in self.failed)
        return f"{self.action}: {len(self.succeeded)}/{len(self.rows)} ok" + (f" ({bad})" if bad else "")


def _row(result: CommandResult) -> ActionRow:
    mav = f"{result.mav_result.name if hasattr(result.mav_result, 'name') else result.mav_result}"
    detail = result.detail or (mav if result.outcome == CommandOutcome.REJECTED else "")
    return ActionRow(result.sysid, result.ok, str(result.outcome), detail, result.attempts)


async def _fan_out(action: str, sysids: Sequence[int], one: Callable[[int], Awaitable[ActionRow]]) -> GroupResult:
    """Run ``one`` for every vehicle concurrently (the link itself caps how many commands are
    outstanding at once)."""
    rows: dict[int, ActionRow] = {}

    async def guarded(sysid: int) -> None:
        try:
            rows[sysid] = await one(sysid)
        except Exception as exc:  # noqa: BLE001 - one vehicle's failure must not hide the others'
            rows[sysid] = ActionRow(sysid, False, "error", f"{type(exc).__name__}: {exc}")

    async with asyncio.TaskGroup() as tg:
        for s in sysids:
            tg.create_task(guarded(int(s)))
    return GroupResult(action, tuple(rows[int(s)] for s in sysids))


async def arm_all(link: Link, sysids: Sequence[int], *, force: bool = False) -> GroupResult:
    async def one(s: int) -> ActionRow:
        return _row(await link.arm(s, force=force))
    return await _fan_out("arm", sysids, one)


async def disarm_all(link: Link, sysids: Sequence[int], *, force: bool = False) -> GroupResult:
    async def one(s: int) -> ActionRow:
        return _row(await link.disarm(s, force=force))
    return await _fan_out("disarm", sysids, one)


def takeoff_altitudes(n: int, alt_m: float, separation_m: float) -> list[float]:
    """Take-off heights above home, one per vehicle: ``alt_m``, ``alt_m + sep``, ... so that no
    two vehicles level off at the same height, whatever their horizontal spacing."""
    return [alt_m + k * separation_m for k in range(n)]


async def takeoff_all(link: Link, sysids: Sequence[int], alt_m: float, *, separation_m: float = 1.0,
                      wait: bool = True, tolerance_m: float = 1.0, timeout_s: float = 60.0) -> GroupResult:
    """NAV_TAKEOFF every vehicle to its own height above its home (``takeoff_altitudes``); with
    ``wait``, each row is ok only once the vehicle is within ``tolerance_m`` of its height."""
    heights = dict(zip(sysids, takeoff_altitudes(len(sysids), alt_m, separation_m), strict=True))

    async def one(s: int) -> ActionRow:
        rec = link.record(s)
        if rec is None:
            return ActionRow(s, False, str(CommandOutcome.NOT_SENT), "never heard")
        # home altitude: HOME_POSITION, else the EKF origin (PX4 sets both where it boots), else
        # GLOBAL_POSITION_INT's alt - relative_alt
        if rec.home is not None:
            home_alt = rec.home.alt_m
        elif rec.origin is not None:
            home_alt = rec.origin.alt_m
        else:
            home_alt = float(rec.global_deg_m[2] - rec.relative_alt_m)
        if not math.isfinite(home_alt):
            return ActionRow(s, False, "no_home", "home altitude unknown")
        result = await link.takeoff(s, home_alt + heights[s])
        if not result.ok or not wait:
            return _row(result)
        target = heights[s]
        reached = await link.wait_for_state(
            s, lambda r: math.isfinite(r.relative_alt_m) and abs(r.relative_alt_m - target) < tolerance_m, timeout_s)
        if not reached:
            return ActionRow(s, False, "not_confirmed", f"not at {target:.1f} m within {timeout_s} s", result.attempts)
        return ActionRow(s, True, "confirmed", f"at {target:.1f} m", result.attempts)
    return await _fan_out("takeoff", sysids, one)


async def start_offboard(link: Link, sysids: Sequence[int], *, lead_s: float = 1.2, confirm_s: float = 3.0
                         ) -> GroupResult:
    """Stream (hold) setpoints to every vehicle, wait ``lead_s`` (PX4 wants the stream for more
    than a second before it accepts OFFBOARD), then request OFFBOARD and confirm it by HEARTBEAT."""
    streaming = [s for s in sysids if link.start_stream(s)]
    await link.clock.sleep(lead_s)

    async def one(s: int) -> ActionRow:
        if s not in streaming:
            return ActionRow(s, False, str(CommandOutcome.NOT_SENT), "cannot stream (unknown or duplicate)")
        result = await link.set_mode(s, FlightMode.OFFBOARD)
        for _ in range(3):  # TEMPORARILY_REJECTED: the vehicle has not seen enough of the stream yet
            if result.mav_result != MavResult.TEMPORARILY_REJECTED:
                break
            await link.clock.sleep(0.5)
            result = await link.set_mode(s, FlightMode.OFFBOARD)
        if not result.ok:
            return _row(result)
        ok = await link.wait_for_state(s, lambda r: r.custom_mode == FlightMode.OFFBOARD, confirm_s)
        return ActionRow(s, ok, "confirmed" if ok else "not_confirmed",
                         "" if ok else "HEARTBEAT never showed OFFBOARD", result.attempts)
    return await _fan_out("offboard", sysids, one)


async def _mode_then_unstream(link: Link, action: str, sysids: Sequence[int],
                              send: Callable[[int], Awaitable[CommandResult]]) -> GroupResult:
    async def one(s: int) -> ActionRow:
        result = await send(s)
        if result.ok:
            link.stop_stream(s)
        return _row(result)
    return await _fan_out(action, sysids, one)


async def hold_all(link: Link, sysids: Sequence[int]) -> GroupResult:
    return await _mode_then_unstream(link, "hold", sysids, link.hold)


async def land_all(link: Link, sysids: Sequence[int]) -> GroupResult:
    return await _mode_then_unstream(link, "land", sysids, link.land)


async def rtl_all(link: Link, sysids: Sequence[int]) -> GroupResult:
    return await _mode_then_unstream(link, "rtl", sysids, link.return_to_launch)


async def leave_swarm(link: Link, sysids: Sequence[int]) -> GroupResult:
    """PX4 Hold (AUTO_LOITER: the autopilot holds the position itself), then no more setpoints.
    A vehicle whose HOLD is refused keeps its stream (the loop then holds it on zero velocity)
    rather than be left in OFFBOARD without setpoints."""
    return await _mode_then_unstream(link, "leave", sysids, link.hold)


async def rejoin_swarm(link: Link, sysids: Sequence[int], *, lead_s: float = 1.2, confirm_s: float = 3.0
                       ) -> GroupResult:
    """Back to OFFBOARD as ``start_offboard`` does it (stream first, then the mode, confirmed by
    HEARTBEAT); the caller hands the vehicles that made it back to the swarm."""
    result = await start_offboard(link, sysids, lead_s=lead_s, confirm_s=confirm_s)
    return GroupResult("rejoin", result.rows)


async def wait_landed(link: Link, sysids: Sequence[int], *, timeout_s: float = 120.0) -> GroupResult:
    """Every vehicle on the ground and disarmed (PX4 disarms by itself after landing)."""
    async def one(s: int) -> ActionRow:
        ok = await link.wait_for_state(
            s, lambda r: not r.armed and r.landed_state in (MavLandedState.ON_GROUND, MavLandedState.UNDEFINED),
            timeout_s)
        return ActionRow(s, ok, "confirmed" if ok else "not_confirmed", "" if ok else "still armed or in air")
    return await _fan_out("landed", sysids, one)


class KillMethod:
    TERMINATE = "terminate"  # MAV_CMD_DO_FLIGHTTERMINATION: motors off, whatever the state
    FORCE_DISARM = "force_disarm"  # COMPONENT_ARM_DISARM with the force magic


async def kill_all(link: Link, sysids: Sequence[int], *, confirm: bool, method: str = KillMethod.FORCE_DISARM
                   ) -> GroupResult:
    """Stop the motors of every vehicle in ``sysids``. The vehicles fall: ``confirm`` must be True."""
    if not confirm:
        raise PermissionError("kill_all drops the vehicles out of the sky: call it with confirm=True")
    if method not in (KillMethod.TERMINATE, KillMethod.FORCE_DISARM):
        raise ValueError(f"kill_all: unknown method {method!r}")

    async def one(s: int) -> ActionRow:
        link.stop_stream(s)
        if method == KillMethod.TERMINATE:
            return _row(await link.terminate(s))
        return _row(await link.disarm(s, force=True))
    return await _fan_out(f"kill ({method})", sysids, one)
