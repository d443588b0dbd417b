"""Group actions: one command fanned out to many vehicles, a per-vehicle result table back.

Every action runs its per-vehicle parts concurrently in a ``TaskGroup`` and never stops at the
first failure: the caller gets a :class:`GroupResult` saying who acknowledged, who did not and
why. Nothing here knows Couzin; it drives a ``Link``.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass

from gcs.link import CommandOutcome, CommandResult, Link
from gcs.link.enums import MavLandedState, MavResult
from gcs.loop.proof import ARMED, DISARMED, PROOF_TIMEOUT_S, Proof, mode_is
from px4_contract import FlightMode

__all__ = ["ActionRow", "GroupResult", "KillMethod", "arm_all", "disarm_all", "hold_all", "kill_all", "land_all",
           "leave_swarm", "rejoin_swarm", "rtl_all", "start_offboard", "takeoff_all", "takeoff_altitudes",
           "wait_landed"]


@dataclass(frozen=True, slots=True)
class ActionRow:
    """One vehicle's result: the COMMAND_ACK *and* the state change it should cause (``proof``),
    with the link-clock times of the send, the ACK and the observed change (NaN: none)."""

    sysid: int
    ok: bool
    outcome: str  # CommandOutcome value, or "confirmed"/"not_confirmed" for state checks
    detail: str = ""
    attempts: int = 0
    sent_s: float = math.nan
    ack_s: float = math.nan
    proof_s: float = math.nan
    proof: str = ""  # what was observed ("mode AUTO_LAND"), or what was awaited in vain

    @property
    def ack_after_s(self) -> float:
        return self.ack_s - self.sent_s

    @property
    def proof_after_s(self) -> float:
        return self.proof_s - self.sent_s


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

    @property
    def sysids(self) -> list[int]:
        return [r.sysid for r in self.rows]

    @staticmethod
    def _spread(values: list[float]) -> float:
        finite = [v for v in values if math.isfinite(v)]
        return max(finite) - min(finite) if len(finite) >= 2 else (0.0 if finite else math.nan)

    @property
    def send_skew_s(self) -> float:
        """Latest minus earliest first send over the target (how concurrent the fan-out was)."""
        return self._spread([r.sent_s for r in self.rows])

    @property
    def ack_skew_s(self) -> float:
        """Latest minus earliest COMMAND_ACK over the target (link clock)."""
        return self._spread([r.ack_s for r in self.rows])

    @property
    def proof_skew_s(self) -> float:
        """Latest minus earliest observed state change over the target."""
        return self._spread([r.proof_s for r in self.rows])

    def skew_text(self) -> str:
        parts = [f"{name} skew {v * 1e3:.0f} ms" for name, v in (("send", self.send_skew_s), ("ACK", self.ack_skew_s),
                                                                  ("proof", self.proof_skew_s)) if math.isfinite(v)]
        return ", ".join(parts)

    def describe(self) -> str:
        if not self.rows:
            return f"{self.action}: no vehicles"
        bad = "; ".join(f"sysid {r.sysid}: {r.outcome} {r.detail}".strip() for r in self.failed)
        skew = self.skew_text() if len(self.rows) > 1 else ""
        return (f"{self.action}: {len(self.succeeded)}/{len(self.rows)} ok" + (f" ({bad})" if bad else "")
                + (f" [{skew}]" if skew else ""))


def _row(result: CommandResult) -> ActionRow:
    mav = f"{result.mav_result.name if hasattr(result.mav_result, 'name') else result.mav_result}"
    detail = result.detail or (mav if result.outcome == CommandOutcome.REJECTED else "")
    ack = result.sent_s + result.elapsed_s if result.outcome in (CommandOutcome.ACCEPTED, CommandOutcome.REJECTED) \
        else math.nan
    return ActionRow(result.sysid, result.ok, str(result.outcome), detail, result.attempts, result.sent_s, ack)


async def _proven(link: Link, result: CommandResult, proof: Proof | None,
                  timeout_s: float = PROOF_TIMEOUT_S) -> ActionRow:
    """The ACK's row, and for an ACCEPTED command the observed state change within ``timeout_s``
    (link clock): ACCEPTED without the change is a failure (``not_confirmed``)."""
    row = _row(result)
    if not result.ok or proof is None:
        return row
    ok = await link.wait_for_state(result.sysid, proof.holds, timeout_s)
    rec = link.record(result.sysid)
    if ok:
        return dataclasses.replace(row, outcome="confirmed", proof_s=link.clock.now(), proof=proof.what)
    now = proof.describe_state(rec) if rec is not None else "not heard"
    return dataclasses.replace(row, ok=False, outcome="not_confirmed", proof=proof.what,
                               detail=f"ACCEPTED, but no {proof.what} within {timeout_s:g} s ({now})")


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
        return await _proven(link, await link.arm(s, force=force), ARMED)
    return await _fan_out("arm", sysids, one)


async def disarm_all(link: Link, sysids: Sequence[int], *, force: bool = False) -> GroupResult:
    async def one(s: int) -> ActionRow:
        return await _proven(link, await link.disarm(s, force=force), DISARMED)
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
        row = _row(result)
        if not reached:
            return dataclasses.replace(row, ok=False, outcome="not_confirmed", proof=f"at {target:.1f} m",
                                       detail=f"not at {target:.1f} m within {timeout_s} s")
        return dataclasses.replace(row, outcome="confirmed", detail=f"at {target:.1f} m", proof=f"at {target:.1f} m",
                                   proof_s=link.clock.now())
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
        row = await _proven(link, result, mode_is(FlightMode.OFFBOARD), confirm_s)
        if not row.ok and row.outcome == "not_confirmed":
            row = dataclasses.replace(row, detail="HEARTBEAT never showed OFFBOARD")
        return row
    return await _fan_out("offboard", sysids, one)


async def _mode_then_unstream(link: Link, action: str, sysids: Sequence[int],
                              send: Callable[[int], Awaitable[CommandResult]], proof: Proof) -> GroupResult:
    async def one(s: int) -> ActionRow:
        result = await send(s)
        if result.ok:
            link.stop_stream(s)
        return await _proven(link, result, proof)
    return await _fan_out(action, sysids, one)


HOLD_PROOF = mode_is(FlightMode.AUTO_LOITER)
LAND_PROOF = mode_is(FlightMode.AUTO_LAND)
RTL_PROOF = mode_is(FlightMode.AUTO_RTL)


async def hold_all(link: Link, sysids: Sequence[int]) -> GroupResult:
    return await _mode_then_unstream(link, "hold", sysids, link.hold, HOLD_PROOF)


async def land_all(link: Link, sysids: Sequence[int]) -> GroupResult:
    return await _mode_then_unstream(link, "land", sysids, link.land, LAND_PROOF)


async def rtl_all(link: Link, sysids: Sequence[int]) -> GroupResult:
    return await _mode_then_unstream(link, "rtl", sysids, link.return_to_launch, RTL_PROOF)


async def leave_swarm(link: Link, sysids: Sequence[int]) -> GroupResult:
    """PX4 Hold (AUTO_LOITER: the autopilot holds the position itself), then no more setpoints.
    A vehicle whose HOLD is refused keeps its stream (the loop then holds it on zero velocity)
    rather than be left in OFFBOARD without setpoints."""
    return await _mode_then_unstream(link, "leave", sysids, link.hold, HOLD_PROOF)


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
            return await _proven(link, await link.terminate(s), DISARMED)
        return await _proven(link, await link.disarm(s, force=True), DISARMED)
    return await _fan_out(f"kill ({method})", sysids, one)
