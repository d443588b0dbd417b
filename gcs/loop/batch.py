"""Batch upload to many vehicles: a mission, fence or rally plan, or a set of parameters, each
checked by reading it back, reported per vehicle, and retried for the failures only.

    result = await upload_plans(link, sysids, MavMissionType.MISSION, items, rounds=3)
    result = await set_params(link, sysids, {"MPC_XY_CRUISE": 4.0}, rounds=3)
    result.rows   # one ActionRow per vehicle: "verified" (read back equal), or why not, and in which round

Every vehicle of a round runs concurrently; a round after the first sends only to the vehicles
that failed the one before (an upload refused, timed out, or read back different), so a vehicle
that took its plan is never sent it twice.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Awaitable, Callable, Mapping, Sequence

from gcs.link import Link, mission
from gcs.link.mission import MissionItem
from gcs.loop.actions import ActionRow, GroupResult, _fan_out
from px4_contract.mavlink_enums import MavMissionType

__all__ = ["plans_equal", "set_params", "upload_plans"]

_FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "z")
_INT_FIELDS = ("command", "frame", "x", "y", "autocontinue")


def _close(a: float, b: float) -> bool:
    """Equal as MAVLink carries them (float32 fields): NaN equals NaN."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b))


def plans_equal(sent: Sequence[MissionItem], read: Sequence[MissionItem]) -> str:
    """"" when the plan read back is the plan sent; else the first difference in one line."""
    if len(sent) != len(read):
        return f"read back {len(read)} items, sent {len(sent)}"
    for k, (a, b) in enumerate(zip(sent, read, strict=True)):
        for name in _INT_FIELDS:
            if int(getattr(a, name)) != int(getattr(b, name)):
                return f"item {k}: {name} read back {getattr(b, name)}, sent {getattr(a, name)}"
        for name in _FLOAT_FIELDS:
            if not _close(float(getattr(a, name)), float(getattr(b, name))):
                return f"item {k}: {name} read back {getattr(b, name):g}, sent {getattr(a, name):g}"
    return ""


async def _rounds(action: str, sysids: Sequence[int], one: Callable[[int], Awaitable[ActionRow]],
                  rounds: int) -> GroupResult:
    """``one`` for every vehicle, then again for the ones that failed, ``rounds`` times at most."""
    if rounds < 1:
        raise ValueError(f"{action}: rounds must be >= 1, got {rounds}")
    rows: dict[int, ActionRow] = {}
    todo = [int(s) for s in sysids]
    for k in range(1, rounds + 1):
        result = await _fan_out(action, todo, one)
        for r in result.rows:
            rows[r.sysid] = ActionRow(r.sysid, r.ok, r.outcome, f"{r.detail} (round {k})".strip(), k,
                                      r.sent_s, r.ack_s, r.proof_s, r.proof)
        todo = [r.sysid for r in result.rows if not r.ok]
        if not todo:
            break
    return GroupResult(action, tuple(rows[int(s)] for s in sysids))


async def upload_plans(link: Link, sysids: Sequence[int], mission_type: MavMissionType,
                       items: Sequence[MissionItem] | Mapping[int, Sequence[MissionItem]], *, rounds: int = 3
                       ) -> GroupResult:
    """Upload a plan (the same to each vehicle, or one per sysid) and read it back."""
    def plan_of(s: int) -> Sequence[MissionItem]:
        return items[s] if isinstance(items, Mapping) else items  # type: ignore[index]

    async def one(s: int) -> ActionRow:
        plan = list(plan_of(s))
        t0 = link.clock.now()
        result = await mission.upload(link, s, mission_type, plan)
        if not result.ok:
            outcome = "rejected" if result.result is not None else "timeout"
            return ActionRow(s, False, outcome, result.describe(), sent_s=t0)
        acked = link.clock.now()
        try:
            back = await mission.download(link, s, mission_type)
        except mission.MissionTransferError as exc:
            return ActionRow(s, False, "not_verified", f"read-back failed: {exc}", sent_s=t0, ack_s=acked)
        diff = plans_equal(plan, back)
        what = f"{len(plan)} {mission_type.name.lower()} items read back equal"
        if diff:
            return ActionRow(s, False, "not_verified", diff, sent_s=t0, ack_s=acked, proof=what)
        return ActionRow(s, True, "verified", what, sent_s=t0, ack_s=acked, proof_s=link.clock.now(), proof=what)
    return await _rounds(f"upload {mission_type.name.lower()}", sysids, one, rounds)


async def set_params(link: Link, sysids: Sequence[int], values: Mapping[str, float], *, rounds: int = 3
                     ) -> GroupResult:
    """PARAM_SET each value (its echo must match), then PARAM_REQUEST_READ it back."""
    if not values:
        raise ValueError("set_params: no parameters given")

    async def one(s: int) -> ActionRow:
        t0 = link.clock.now()

        async def put(name: str, want: float) -> str:
            try:
                echoed = float(await link.param_set(s, name, want))
            except (TimeoutError, LookupError) as exc:
                return f"{name}: not set ({type(exc).__name__}: {exc})"
            if not _close(echoed, float(want)):
                return f"{name}: echoed {echoed:g}, wanted {want:g}"
            try:
                read = float(await link.param_get(s, name))
            except (TimeoutError, LookupError) as exc:
                return f"{name}: read-back failed ({type(exc).__name__})"
            return "" if _close(read, float(want)) else f"{name}: read back {read:g}, wanted {want:g}"
        errors = [e for e in await asyncio.gather(*(put(n, v) for n, v in values.items())) if e]
        names = ", ".join(f"{n}={v:g}" for n, v in values.items())
        if errors:
            return ActionRow(s, False, "not_verified", "; ".join(errors), sent_s=t0)
        return ActionRow(s, True, "verified", f"{names} read back", sent_s=t0, proof_s=link.clock.now(),
                         proof=f"{names} read back")
    return await _rounds("params " + ",".join(values), sysids, one, rounds)
