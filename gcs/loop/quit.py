"""What quitting a front-end does to the vehicles still in the air: land them, hold them, or nothing.

The console (``--on-quit``, gcs/console/port.py) and the 3-D view (apps/view.py) apply the same
policy to the same vehicles: heard, armed and not on the ground. A policy that is not
acknowledged within its time is a ``TimeoutError`` the caller reports; a refused one comes back
in the ``GroupResult`` (``ok`` False), never silently.
"""

from __future__ import annotations

import asyncio
import enum

from gcs.link import Fleet
from gcs.loop.actions import GroupResult
from gcs.loop.api import Gcs
from px4_contract.mavlink_enums import MavLandedState

__all__ = ["QuitPolicy", "airborne_sysids", "apply_quit_policy"]


class QuitPolicy(enum.StrEnum):
    LAND = "land"
    HOLD = "hold"
    NONE = "none"


def airborne_sysids(fleet: Fleet) -> list[int]:
    """Vehicles heard, armed and not on the ground: the ones a quit policy acts on."""
    return [int(s) for s, armed, ls, ok in zip(fleet.sysid, fleet.armed, fleet.landed_state, fleet.link_ok, strict=True)
            if ok and armed and int(ls) != MavLandedState.ON_GROUND]


async def apply_quit_policy(gcs: Gcs, policy: QuitPolicy, timeout_s: float) -> GroupResult | None:
    """Apply ``policy`` to the airborne vehicles; None when there is nothing to do. Raises
    ``TimeoutError`` when the vehicles do not acknowledge within ``timeout_s``."""
    snap = gcs.snapshot()
    if policy == QuitPolicy.NONE or snap is None:
        return None
    flying = airborne_sysids(snap.fleet)
    if not flying:
        return None
    verb = gcs.land_all if policy == QuitPolicy.LAND else gcs.hold_all
    async with asyncio.timeout(timeout_s):
        return await verb(flying)
