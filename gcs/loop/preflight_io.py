"""The pre-flight step of bring-up, with I/O: read each vehicle's failsafe parameters, set what
the policy requires, upload the scenario's geofence into the vehicle (fence plan + GF_* limits),
and judge the result with the pure ``gcs.loop.preflight.evaluate``.

Runs per vehicle, all vehicles at once; a vehicle that does not answer gets a verdict that says
so, never an exception. The fence goes up before take-off, so a GCS that dies later still leaves
every vehicle fenced by its own navigator.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Sequence

from gcs.link import Link
from gcs.link import mission
from gcs.loop.preflight import (FAILSAFE_PARAMS, FenceStatus, PreflightPolicy, PreflightReport, Verdict,
                                already_safe, evaluate)
from gcs.types import Environment
from px4_contract.mavlink_enums import MavMissionType

__all__ = ["check_all", "check_vehicle", "fence_ceiling_m"]


def fence_ceiling_m(environment: Environment, ref_alt_m: float, home_alt_m: float) -> float:
    """GF_MAX_VER_DIST for a vehicle whose home is at ``home_alt_m`` AMSL: the fence box's top
    (world NED around a reference at ``ref_alt_m``) as a height above that home."""
    top_amsl = ref_alt_m - float(environment.geofence_min_ned[2])  # type: ignore[index]
    return max(0.0, top_amsl - home_alt_m)


async def _read(link: Link, sysid: int, names: Sequence[str]) -> dict[str, float | None]:
    async def one(name: str) -> float | None:
        try:
            return float(await link.param_get(sysid, name))
        except (TimeoutError, LookupError):
            return None
    return dict(zip(names, await asyncio.gather(*(one(n) for n in names)), strict=True))


async def _set(link: Link, sysid: int, name: str, want: float) -> float | None:
    try:
        return float(await link.param_set(sysid, name, want))
    except (TimeoutError, LookupError):
        return None  # the verdict reads the value the vehicle still has


async def _fence(link: Link, sysid: int, environment: Environment, policy: PreflightPolicy
                 ) -> tuple[FenceStatus, list[str]]:
    if not environment.has_geofence:
        return FenceStatus.NOT_REQUIRED, []
    ref = link.reference
    if ref is None:
        return FenceStatus.PENDING, []
    if not policy.apply:  # check only: is there a fence on the vehicle?
        try:
            items = await mission.download(link, sysid, MavMissionType.FENCE)
        except mission.MissionTransferError:
            return FenceStatus.FAILED, []
        return (FenceStatus.UPLOADED if items else FenceStatus.FAILED), []
    items = mission.fence_box_items(environment.geofence_min_ned, environment.geofence_max_ned, ref)  # type: ignore[arg-type]
    result = await mission.upload(link, sysid, MavMissionType.FENCE, items)
    if not result.ok:
        return FenceStatus.FAILED, [result.describe()]
    notes = []
    rec = link.record(sysid)
    home = (rec.home or rec.origin) if rec is not None else None
    if home is not None and math.isfinite(home.alt_m):
        ceiling = fence_ceiling_m(environment, ref.alt_m, home.alt_m)
        try:
            echoed = float(await link.param_set(sysid, "GF_MAX_VER_DIST", ceiling))
            notes.append(f"GF_MAX_VER_DIST={echoed:.1f}")
        except (TimeoutError, LookupError):
            return FenceStatus.FAILED, ["GF_MAX_VER_DIST not set"]
    return FenceStatus.UPLOADED, notes


async def check_vehicle(link: Link, sysid: int, environment: Environment, policy: PreflightPolicy) -> Verdict:
    before = await _read(link, sysid, FAILSAFE_PARAMS)
    values = dict(before)
    if all(x is None for x in values.values()):  # answers no parameters at all: set nothing, upload nothing
        return evaluate(sysid, values, policy, FenceStatus.NOT_REQUIRED)
    changed: list[str] = []
    if policy.apply:
        todo = [(n, w) for n, w in policy.values.items()
                if (have := values.get(n)) is None
                or not (abs(have - w) <= 1e-6 * max(1.0, abs(w))
                        or (n not in policy.exact and already_safe(n, have, policy)))]
        echoes = await asyncio.gather(*(_set(link, sysid, n, w) for n, w in todo))
        for (name, _), echoed in zip(todo, echoes, strict=True):
            if echoed is None:
                continue
            have = values.get(name)
            if name in values:
                values[name] = echoed
            changed.append(f"{name} {'?' if have is None else f'{have:g}'}->{echoed:g}")
    fence, notes = await _fence(link, sysid, environment, policy)
    detail = "; ".join(notes) if fence == FenceStatus.FAILED else ""
    return evaluate(sysid, values, policy, fence, tuple(changed + notes), detail)


async def check_all(link: Link, sysids: Sequence[int], environment: Environment, policy: PreflightPolicy
                    ) -> PreflightReport:
    async def guarded(s: int) -> Verdict:
        try:
            return await check_vehicle(link, s, environment, policy)
        except Exception as exc:  # noqa: BLE001 - one vehicle's failure must not hide the others'
            return Verdict(s, False, f"preflight failed: {type(exc).__name__}: {exc}", ())
    verdicts = await asyncio.gather(*(guarded(int(s)) for s in sysids))
    return PreflightReport(tuple(verdicts))
