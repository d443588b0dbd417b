"""One mission item as both sides of the wire hold it: the GCS plans, uploads and downloads them
(gcs/link/mission.py), the vehicles store, check and fly them (vehicles/mission_*).

The fields are MISSION_ITEM_INT's (mavlink.io "Mission Protocol"; common.xml MISSION_ITEM_INT):
``x``, ``y`` are degrees * 1e7 in global frames (metres * 1e4 in local ones), ``z`` metres.
``seq`` is the item's place in its plan and ``mission_type`` the plan's (mission, fence,
rally): a plan being written on the GCS leaves both at 0 and numbers the items as it sends them.
Construct by keyword past ``command``/``frame``; the order of the rest is not part of the contract.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from px4_contract.mavlink_enums import MavFrame, MavMissionType

__all__ = ["MissionItem"]


@dataclass(frozen=True, slots=True)
class MissionItem:
    command: int
    frame: int = MavFrame.GLOBAL_INT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    autocontinue: int = 1
    seq: int = 0
    mission_type: int = MavMissionType.MISSION
    current: int = 0

    @classmethod
    def from_message(cls, msg: Any, *, x: int | None = None, y: int | None = None) -> MissionItem:
        """The item a decoded MISSION_ITEM_INT carries (any object with its fields); ``x``/``y``
        replace the message's (a receiver that scaled a deprecated MISSION_ITEM's floats)."""
        return cls(command=int(msg.command), frame=int(msg.frame), param1=float(msg.param1),
                   param2=float(msg.param2), param3=float(msg.param3), param4=float(msg.param4),
                   x=int(msg.x if x is None else x), y=int(msg.y if y is None else y), z=float(msg.z),
                   autocontinue=int(msg.autocontinue), seq=int(msg.seq),
                   mission_type=int(getattr(msg, "mission_type", MavMissionType.MISSION)),
                   current=int(getattr(msg, "current", 0)))
