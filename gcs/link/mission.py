"""The GCS's side of the MAVLink mission protocol: upload, download and clear a vehicle's
mission, fence or rally plan, over ``Link``'s public API only (``send``, ``expect``, ``clock``).

    result = await upload(link, sysid, MavMissionType.FENCE, fence_box_items(lo, hi, ref))
    items = await download(link, sysid, MavMissionType.FENCE)
    result = await clear(link, sysid, MavMissionType.FENCE)

Sequences and timing from the MAVLink mission protocol (mavlink.io, "Mission Protocol"): the
client re-sends a request it got no answer to after a timeout (1.5 s by default, 250 ms while
items flow), five times at most, then gives up; every operation ends with MISSION_ACK. Times are
on the link's clock (simulated time in sped-up runs), never shorter than the link's
``command_timeout_min_wall_s`` of wall time.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from gcs.clock import clock_timeout
from gcs.frames import GeoPoint, ned_to_geodetic
from gcs.link.enums import MavComponent
from px4_contract.mavlink_enums import MavCmd, MavFrame, MavMissionResult, MavMissionType
from px4_contract.mission import MissionItem

if TYPE_CHECKING:
    from gcs.link import Link

__all__ = ["MissionTransferError", "MissionItem", "TransferResult", "clear", "download", "fence_box_items", "upload"]

DEFAULT_TIMEOUT_S = 1.5
ITEM_TIMEOUT_S = 0.25
RETRIES = 5
_REQUEST_INT = mavlink.MAVLINK_MSG_ID_MISSION_REQUEST_INT
_REQUEST = mavlink.MAVLINK_MSG_ID_MISSION_REQUEST
_ACK = mavlink.MAVLINK_MSG_ID_MISSION_ACK
_COUNT = mavlink.MAVLINK_MSG_ID_MISSION_COUNT
_ITEM_INT = mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT


@dataclass(frozen=True, slots=True)
class TransferResult:
    sysid: int
    mission_type: MavMissionType
    result: MavMissionResult | None  # None: no MISSION_ACK (timeout or no link)
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.result == MavMissionResult.ACCEPTED

    def describe(self) -> str:
        what = self.result.name if self.result is not None else "no MISSION_ACK"
        return f"{self.mission_type.name.lower()} plan of sysid {self.sysid}: {what} {self.detail}".strip()


class MissionTransferError(RuntimeError):
    """A download failed; ``result`` says how."""

    def __init__(self, result: TransferResult) -> None:
        super().__init__(result.describe())
        self.result = result


class _Replies:
    """MISSION_REQUEST_INT / MISSION_REQUEST / MISSION_ACK / MISSION_COUNT / MISSION_ITEM_INT of one
    vehicle and one plan type, in arrival order: each ``expect`` predicate feeds one queue."""

    def __init__(self, link: Link, sysid: int, mission_type: int, msgids: Sequence[int]) -> None:
        self.queue: asyncio.Queue[Any] = asyncio.Queue()
        self._cms: list[Any] = []
        our = link.config.system_id

        def feed(m: Any) -> bool:
            if getattr(m, "mission_type", 0) == mission_type and getattr(m, "target_system", our) in (0, our):
                self.queue.put_nowait(m)
            return False  # kept here, not in the link's inbox
        for msgid in msgids:
            self._cms.append(link.expect(sysid, msgid, feed))

    def __enter__(self) -> _Replies:
        for cm in self._cms:
            cm.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        for cm in reversed(self._cms):
            cm.__exit__(*exc)


def _timeout(link: Link, t_s: float) -> float:
    return link.core.ack_timeout(t_s)


async def _next(link: Link, replies: _Replies, timeout_s: float) -> Any:
    try:
        return await clock_timeout(link.clock, replies.queue.get(), _timeout(link, timeout_s))
    except TimeoutError:
        return None


def _item_msg(sysid: int, seq: int, item: MissionItem, mission_type: int) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_mission_item_int_message(
        sysid, MavComponent.AUTOPILOT1, seq, int(item.frame), int(item.command), 0, item.autocontinue,
        item.param1, item.param2, item.param3, item.param4, int(item.x), int(item.y), float(item.z), mission_type)


async def upload(link: Link, sysid: int, mission_type: MavMissionType, items: Sequence[MissionItem], *,
                 timeout_s: float = DEFAULT_TIMEOUT_S, retries: int = RETRIES) -> TransferResult:
    """MISSION_COUNT, then each MISSION_ITEM_INT the vehicle asks for, until its MISSION_ACK."""
    mt = int(mission_type)
    count_msg = mavlink.MAVLink_mission_count_message(sysid, MavComponent.AUTOPILOT1, len(items), mt)
    with _Replies(link, sysid, mt, (_REQUEST_INT, _REQUEST, _ACK)) as replies:
        last = count_msg
        misses = 0
        sent_seq, sent_at = -1, -math.inf
        if not link.send(sysid, last):
            return TransferResult(sysid, mission_type, None, "no link")
        wait = timeout_s
        while misses <= retries:
            msg = await _next(link, replies, wait)
            if msg is None:
                misses += 1
                link.send(sysid, last)
                continue
            if msg.get_msgId() == _ACK:
                try:
                    result = MavMissionResult(msg.type)
                except ValueError:
                    result = MavMissionResult.ERROR
                return TransferResult(sysid, mission_type, result)
            seq = int(msg.seq)
            now = link.clock.now()
            if seq == sent_seq and now - sent_at < _timeout(link, ITEM_TIMEOUT_S):
                continue  # the vehicle's re-request crossed our item on the way: it is coming
            if not 0 <= seq < len(items):
                link.send(sysid, mavlink.MAVLink_mission_ack_message(
                    sysid, MavComponent.AUTOPILOT1, MavMissionResult.INVALID_SEQUENCE, mt))
                return TransferResult(sysid, mission_type, MavMissionResult.INVALID_SEQUENCE, f"asked for item {seq}")
            last = _item_msg(sysid, seq, items[seq], mt)
            link.send(sysid, last)
            sent_seq, sent_at = seq, now
            misses = 0
            wait = max(timeout_s, ITEM_TIMEOUT_S)
        return TransferResult(sysid, mission_type, None, f"after {retries} retries")


async def download(link: Link, sysid: int, mission_type: MavMissionType, *, timeout_s: float = DEFAULT_TIMEOUT_S,
                   retries: int = RETRIES) -> list[MissionItem]:
    """MISSION_REQUEST_LIST, MISSION_COUNT, MISSION_REQUEST_INT for each item, MISSION_ACK."""
    mt = int(mission_type)
    items: list[MissionItem] = []
    with _Replies(link, sysid, mt, (_COUNT, _ITEM_INT, _ACK)) as replies:
        request = mavlink.MAVLink_mission_request_list_message(sysid, MavComponent.AUTOPILOT1, mt)
        count: int | None = None
        misses = 0
        if not link.send(sysid, request):
            raise MissionTransferError(TransferResult(sysid, mission_type, None, "no link"))
        while misses <= retries:
            msg = await _next(link, replies, timeout_s if count is None else max(timeout_s, ITEM_TIMEOUT_S))
            if msg is None:
                misses += 1
                link.send(sysid, request)
                continue
            mid = msg.get_msgId()
            if mid == _ACK:
                raise MissionTransferError(TransferResult(sysid, mission_type, MavMissionResult(msg.type)))
            if mid == _COUNT and count is None:
                count = int(msg.count)
            elif mid == _ITEM_INT and count is not None and int(msg.seq) == len(items):
                items.append(MissionItem.from_message(msg))
            else:
                continue  # a duplicate or out of order: the request below asks again
            misses = 0
            if count is not None and len(items) == count:
                link.send(sysid, mavlink.MAVLink_mission_ack_message(
                    sysid, MavComponent.AUTOPILOT1, MavMissionResult.ACCEPTED, mt))
                return items
            request = mavlink.MAVLink_mission_request_int_message(sysid, MavComponent.AUTOPILOT1, len(items), mt)
            link.send(sysid, request)
        raise MissionTransferError(TransferResult(sysid, mission_type, None, f"after {retries} retries"))


async def clear(link: Link, sysid: int, mission_type: MavMissionType, *, timeout_s: float = DEFAULT_TIMEOUT_S,
                retries: int = RETRIES) -> TransferResult:
    mt = int(mission_type)
    msg = mavlink.MAVLink_mission_clear_all_message(sysid, MavComponent.AUTOPILOT1, mt)
    with _Replies(link, sysid, mt, (_ACK,)) as replies:
        for _ in range(retries + 1):
            if not link.send(sysid, msg):
                return TransferResult(sysid, mission_type, None, "no link")
            ack = await _next(link, replies, timeout_s)
            if ack is not None:
                return TransferResult(sysid, mission_type, MavMissionResult(ack.type))
    return TransferResult(sysid, mission_type, None, f"after {retries} retries")


def fence_box_items(min_ned: np.ndarray, max_ned: np.ndarray, reference: GeoPoint) -> list[MissionItem]:
    """The horizontal box [min, max] of world NED as one inclusion polygon (four vertices, in
    order round the box), in degrees * 1e7 around ``reference``. PX4's fence polygons have no
    altitude: the ceiling goes to GF_MAX_VER_DIST."""
    lo, hi = np.asarray(min_ned, dtype=float), np.asarray(max_ned, dtype=float)
    corners = np.array([[lo[0], lo[1], 0.0], [hi[0], lo[1], 0.0], [hi[0], hi[1], 0.0], [lo[0], hi[1], 0.0]])
    lat, lon, _ = ned_to_geodetic(corners, reference)
    return [MissionItem(MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION, MavFrame.GLOBAL_INT, 4.0,
                     x=int(round(float(la) * 1e7)), y=int(round(float(lo_) * 1e7)))
            for la, lo_ in zip(lat, lon, strict=True)]
