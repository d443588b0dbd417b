"""Pre-flight check: would each vehicle fail safe on its own? A pure evaluation of the failsafe
parameters read from the vehicles, one verdict and a one-line reason per vehicle.

    policy = PreflightPolicy()                       # what the swarm requires
    verdict = evaluate(sysid, values, policy, fence=FenceStatus.UPLOADED)
    verdict.ok, verdict.reason                       # "NAV_DLL_ACT=0: no action on data-link loss"

What is checked (PX4 parameter reference, docs.px4.io): COM_OF_LOSS_T (offboard setpoints lost
for this long is a failsafe; > 0 and at most ``max_offboard_loss_s``), COM_OBL_RC_ACT (what then:
Return, Land or Hold; Position/Altitude/Manual need an RC the swarm does not have, Terminate and
Disarm drop the vehicle), NAV_DLL_ACT (on loss of the GCS link: Hold, Return or Land; 0 = no action
is PX4's default, 5/6 terminate/disarm), GF_ACTION (on a fence breach: Hold, Return or Land; 0 none
and 1 warning only do nothing, 4 terminate drops it), and that the scenario's fence lives in the
vehicle when the scenario has one. ``policy.values`` are what the GCS sets before it checks,
for each failsafe parameter whose value on the vehicle would not fail safe (``already_safe``): an
operator's own safe choice (COM_OBL_RC_ACT = Land where the policy says Hold) is left alone.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from px4_contract import DllAction, GeofenceAction, OffboardLossAction

__all__ = ["FAILSAFE_PARAMS", "FenceStatus", "PreflightPolicy", "PreflightReport", "Verdict", "already_safe",
           "evaluate"]

FAILSAFE_PARAMS = ("COM_OF_LOSS_T", "COM_OBL_RC_ACT", "NAV_DLL_ACT", "GF_ACTION")
SAFE_OFFBOARD_LOSS = frozenset({OffboardLossAction.RETURN, OffboardLossAction.LAND, OffboardLossAction.HOLD})
SAFE_DLL = frozenset({DllAction.HOLD, DllAction.RETURN, DllAction.LAND})
SAFE_GEOFENCE = frozenset({GeofenceAction.HOLD, GeofenceAction.RETURN, GeofenceAction.LAND})


class FenceStatus(enum.StrEnum):
    NOT_REQUIRED = "not required"  # the scenario has no geofence
    UPLOADED = "uploaded"
    FAILED = "failed"
    PENDING = "pending"


@dataclass(frozen=True, slots=True)
class PreflightPolicy:
    """What the swarm requires of each vehicle; ``apply``: set ``values`` before checking (False:
    check what the vehicles have, change nothing)."""

    values: Mapping[str, float] = field(default_factory=lambda: {
        "COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": float(OffboardLossAction.HOLD),
        "NAV_DLL_ACT": float(DllAction.HOLD), "GF_ACTION": float(GeofenceAction.HOLD)})
    apply: bool = True
    max_offboard_loss_s: float = 2.0
    # set to ``values`` whatever the vehicle has, even a safe choice of its own: what a scenario's
    # [failsafe] table names (docs/scenarios.md)
    exact: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        unknown = set(self.values) - set(FAILSAFE_PARAMS) - {"GF_MAX_HOR_DIST", "GF_MAX_VER_DIST", "COM_DL_LOSS_T"}
        if unknown:
            raise ValueError(f"PreflightPolicy.values: unknown parameters {sorted(unknown)}")
        if not set(self.exact) <= set(self.values):
            raise ValueError(f"PreflightPolicy.exact: {sorted(set(self.exact) - set(self.values))} not in values")
        if not (self.max_offboard_loss_s > 0 and math.isfinite(self.max_offboard_loss_s)):
            raise ValueError("PreflightPolicy.max_offboard_loss_s must be > 0")


@dataclass(frozen=True, slots=True)
class Verdict:
    sysid: int
    ok: bool
    reason: str  # one line; "" when ok
    values: tuple[tuple[str, float | None], ...]  # the failsafe parameters as read (None: not read)
    changed: tuple[str, ...] = ()  # "NAV_DLL_ACT 0->1" for what the GCS set
    fence: FenceStatus = FenceStatus.NOT_REQUIRED

    def value(self, name: str) -> float | None:
        return dict(self.values).get(name)


@dataclass(frozen=True, slots=True)
class PreflightReport:
    """Every vehicle's verdict, and whether the operator overrode a refusal."""

    verdicts: tuple[Verdict, ...] = ()
    override: bool = False

    def verdict(self, sysid: int) -> Verdict | None:
        return next((v for v in self.verdicts if v.sysid == sysid), None)

    def refused(self, sysids: list[int] | None = None) -> list[Verdict]:
        """Vehicles that would not fail safe, or were never checked (None: all verdicts)."""
        if sysids is None:
            return [v for v in self.verdicts if not v.ok]
        out = []
        for s in sysids:
            v = self.verdict(s)
            out.append(v if v is not None else Verdict(s, False, "not checked", ()))
        return [v for v in out if not v.ok]

    def describe(self, sysids: list[int] | None = None) -> str:
        bad = self.refused(sysids)
        if not bad:
            return f"preflight: {len(self.verdicts)} vehicles would fail safe"
        first = f"sysid {bad[0].sysid}: {bad[0].reason}"
        more = f" (+{len(bad) - 1} more)" if len(bad) > 1 else ""
        return f"preflight refused: {first}{more}"


def already_safe(name: str, value: float, policy: PreflightPolicy) -> bool:
    """Whether the vehicle's own ``value`` of failsafe parameter ``name`` already fails safe, so the
    GCS need not replace it with the policy's (parameters outside FAILSAFE_PARAMS: never)."""
    if not math.isfinite(value):
        return False
    if name == "COM_OF_LOSS_T":
        return 0 < value <= policy.max_offboard_loss_s
    safe = {"COM_OBL_RC_ACT": SAFE_OFFBOARD_LOSS, "NAV_DLL_ACT": SAFE_DLL, "GF_ACTION": SAFE_GEOFENCE}.get(name)
    return safe is not None and value == int(value) and int(value) in safe


def _action(value: float | None, enum_type: type[enum.IntEnum]) -> str:
    if value is None or not math.isfinite(value):
        return "unknown"
    try:
        return enum_type(int(value)).name
    except ValueError:
        return f"unknown ({int(value)})"


def evaluate(sysid: int, values: Mapping[str, float | None], policy: PreflightPolicy,
             fence: FenceStatus = FenceStatus.NOT_REQUIRED, changed: tuple[str, ...] = (),
             fence_detail: str = "") -> Verdict:
    """Every reason this vehicle would not fail safe, in one line (\"\": it would)."""
    def v(name: str) -> float | None:
        x = values.get(name)
        return None if x is None or not math.isfinite(float(x)) else float(x)

    vals = tuple((n, v(n)) for n in FAILSAFE_PARAMS)
    missing = [n for n, x in vals if x is None]
    if missing:
        reason = f"{missing[0]} not read: cannot tell how it fails safe"
    else:
        reason = "; ".join(_reasons(*(float(x) for _, x in vals), policy, fence, fence_detail))  # type: ignore[arg-type]
    return Verdict(sysid, not reason, reason, vals, changed, fence)


def _reasons(loss_t: float, obl: float, dll: float, gf: float, policy: PreflightPolicy,
             fence: FenceStatus, fence_detail: str) -> list[str]:
    out = []
    if not 0 < loss_t <= policy.max_offboard_loss_s:
        late = "never" if loss_t <= 0 else "too late"
        out.append(f"COM_OF_LOSS_T={loss_t:g} s: offboard loss noticed {late} (max {policy.max_offboard_loss_s:g} s)")
    if int(obl) not in SAFE_OFFBOARD_LOSS:
        why = "needs an RC the swarm does not have" if int(obl) <= 2 else "drops the vehicle"
        out.append(f"COM_OBL_RC_ACT={int(obl)} ({_action(obl, OffboardLossAction)}) on offboard loss {why}")
    if int(dll) not in SAFE_DLL:
        what = "no action on data-link loss (PX4's default)" if int(dll) == 0 else (
            f"{_action(dll, DllAction)} on data-link loss drops the vehicle")
        out.append(f"NAV_DLL_ACT={int(dll)}: {what}")
    if fence != FenceStatus.NOT_REQUIRED and int(gf) not in SAFE_GEOFENCE:
        out.append(f"GF_ACTION={int(gf)} ({_action(gf, GeofenceAction)}): a fence breach would not stop it safely")
    if fence in (FenceStatus.FAILED, FenceStatus.PENDING):
        why = f" ({fence_detail})" if fence_detail else ""
        out.append(f"geofence {fence}{why}: the vehicle would have no fence of its own")
    return out
