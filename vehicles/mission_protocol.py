"""The vehicle's side of the MAVLink mission protocol, as a pure state machine (no I/O, no codec).

    server = MissionServer(check=validate_item)
    out = server.on_count(partner, count=5, mission_type=MavMissionType.FENCE, t_s=t)
    out += server.on_item(partner, item, t_s=t)        # ... until the last item
    out += server.tick(t_s=t)                           # re-requests and timeouts
    server.plans[MavMissionType.FENCE]                  # the accepted plan, once ACK'd

Every handler returns the messages to send (``Out*`` dataclasses) and, when an upload or a clear
changed a plan, a ``PlanChanged``; the surface packs them. Sequences (MAVLink mission protocol,
mavlink.io "Mission Protocol"): upload MISSION_COUNT -> MISSION_REQUEST_INT(0..n-1) /
MISSION_ITEM_INT -> MISSION_ACK; download MISSION_REQUEST_LIST -> MISSION_COUNT ->
MISSION_REQUEST_INT / MISSION_ITEM_INT -> MISSION_ACK from the client; MISSION_CLEAR_ALL ->
MISSION_ACK. Timing as PX4's ``MavlinkMissionManager``: an item request is re-sent after
RETRY_TIMEOUT_S (250 ms) without the item, and a transfer idle for PROTOCOL_TIMEOUT_S (5 s) is
given up with a STATUSTEXT "Operation timeout". A new plan replaces the old one only once every
item has arrived and the whole plan is valid; an error leaves the old plan as it was.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

from px4_contract.mavlink_enums import MavMissionResult, MavMissionType
from px4_contract.mission import MissionItem  # the wire's item, shared with the GCS

RETRY_TIMEOUT_S = 0.25
PROTOCOL_TIMEOUT_S = 5.0
MAX_ITEMS = {MavMissionType.MISSION: 1000, MavMissionType.FENCE: 256, MavMissionType.RALLY: 32}
PLAN_TYPES = (MavMissionType.MISSION, MavMissionType.FENCE, MavMissionType.RALLY)

Partner = tuple[int, int]  # (sysid, compid) of the client


@dataclass(frozen=True, slots=True)
class OutCount:
    partner: Partner
    count: int
    mission_type: int


@dataclass(frozen=True, slots=True)
class OutRequest:
    partner: Partner
    seq: int
    mission_type: int


@dataclass(frozen=True, slots=True)
class OutItem:
    partner: Partner
    item: MissionItem


@dataclass(frozen=True, slots=True)
class OutAck:
    partner: Partner
    result: MavMissionResult
    mission_type: int


@dataclass(frozen=True, slots=True)
class OutText:
    text: str


@dataclass(frozen=True, slots=True)
class PlanChanged:
    mission_type: MavMissionType


Out = OutCount | OutRequest | OutItem | OutAck | OutText | PlanChanged
# item check: (item) -> ACCEPTED or the MAV_MISSION_RESULT to refuse it with; plan check: whole plan
ItemCheck = Callable[[MissionItem], MavMissionResult]
PlanCheck = Callable[[MavMissionType, Sequence[MissionItem]], MavMissionResult]


class State(enum.Enum):
    IDLE = "idle"
    RECEIVING = "receiving"  # an upload: we request items
    SENDING = "sending"  # a download: the client requests items


@dataclass
class _Transfer:
    partner: Partner
    mission_type: MavMissionType
    count: int
    items: list[MissionItem] = field(default_factory=list)
    last_recv_s: float = 0.0
    last_sent_s: float = 0.0


def _accept_all(item: MissionItem) -> MavMissionResult:
    return MavMissionResult.ACCEPTED


def _accept_plan(mission_type: MavMissionType, items: Sequence[MissionItem]) -> MavMissionResult:
    return MavMissionResult.ACCEPTED


class MissionServer:
    """One vehicle's three plans and at most one transfer at a time (as PX4)."""

    def __init__(self, check_item: ItemCheck = _accept_all, check_plan: PlanCheck = _accept_plan) -> None:
        self.check_item = check_item
        self.check_plan = check_plan
        self.plans: dict[MavMissionType, tuple[MissionItem, ...]] = {t: () for t in PLAN_TYPES}
        self.plan_ids: dict[MavMissionType, int] = {t: 0 for t in PLAN_TYPES}
        self.current_seq = 0
        self.state = State.IDLE
        self._transfer: _Transfer | None = None
        self._uploads = 0

    # ------------------------------------------------------------------ upload
    def on_count(self, partner: Partner, count: int, mission_type: int, t_s: float) -> list[Out]:
        mtype = _plan_type(mission_type)
        if mtype is None:
            return [OutAck(partner, MavMissionResult.UNSUPPORTED, mission_type)]
        tr = self._transfer
        if self.state == State.RECEIVING and tr is not None:
            if tr.partner == partner and tr.mission_type == mtype and tr.count == count and not tr.items:
                tr.last_sent_s = tr.last_recv_s = t_s  # our first request was lost: ask again
                return [OutRequest(partner, 0, mtype)]
            return [OutText("WPM: REJ. CMD: Busy"), OutAck(partner, MavMissionResult.ERROR, mtype)]
        if self.state == State.SENDING and tr is not None and tr.partner != partner:
            return [OutText("WPM: IGN MISSION_COUNT: Busy"), OutAck(partner, MavMissionResult.ERROR, mtype)]
        if count < 0 or count > MAX_ITEMS[mtype]:
            return [OutAck(partner, MavMissionResult.NO_SPACE, mtype)]
        if count == 0:  # an empty upload clears that plan
            self._idle()
            return self._replace(mtype, ()) + [OutAck(partner, MavMissionResult.ACCEPTED, mtype)]
        self.state = State.RECEIVING
        self._transfer = _Transfer(partner, mtype, count, last_recv_s=t_s, last_sent_s=t_s)
        return [OutRequest(partner, 0, mtype)]

    def on_item(self, partner: Partner, item: MissionItem, t_s: float) -> list[Out]:
        tr = self._transfer
        if self.state != State.RECEIVING or tr is None:
            return []  # a late duplicate after the ACK, or nobody asked: PX4 ignores it too
        if partner != tr.partner or _plan_type(item.mission_type) != tr.mission_type:
            return [OutAck(partner, MavMissionResult.ERROR, item.mission_type)]
        expected = len(tr.items)
        if item.seq < expected:  # a duplicate of an item we have: ignore
            return []
        tr.last_recv_s = t_s
        if item.seq > expected:  # out of sequence: drop it and ask for the one we need
            tr.last_sent_s = t_s
            return [OutRequest(partner, expected, tr.mission_type)]
        result = self.check_item(item)
        if result != MavMissionResult.ACCEPTED:
            self._idle()
            return [OutAck(partner, result, tr.mission_type)]
        tr.items.append(replace(item, current=0))
        if len(tr.items) < tr.count:
            tr.last_sent_s = t_s
            return [OutRequest(partner, len(tr.items), tr.mission_type)]
        items = tuple(tr.items)
        self._idle()
        result = self.check_plan(tr.mission_type, items)
        if result != MavMissionResult.ACCEPTED:
            return [OutAck(partner, result, tr.mission_type)]
        return self._replace(tr.mission_type, items) + [OutAck(partner, MavMissionResult.ACCEPTED, tr.mission_type)]

    # ------------------------------------------------------------------ download
    def on_request_list(self, partner: Partner, mission_type: int, t_s: float) -> list[Out]:
        mtype = _plan_type(mission_type)
        if mtype is None:
            return [OutAck(partner, MavMissionResult.UNSUPPORTED, mission_type)]
        if self.state == State.RECEIVING:
            return [OutText("WPM: IGN REQUEST LIST: Busy"), OutAck(partner, MavMissionResult.ERROR, mtype)]
        count = len(self.plans[mtype])
        if count == 0:
            self._idle()
        else:
            self.state = State.SENDING
            self._transfer = _Transfer(partner, mtype, count, last_recv_s=t_s, last_sent_s=t_s)
        return [OutCount(partner, count, mtype)]

    def on_request(self, partner: Partner, seq: int, mission_type: int, t_s: float) -> list[Out]:
        mtype = _plan_type(mission_type)
        if mtype is None:
            return [OutAck(partner, MavMissionResult.UNSUPPORTED, mission_type)]
        if self.state == State.RECEIVING:
            return [OutAck(partner, MavMissionResult.ERROR, mtype)]
        plan = self.plans[mtype]
        if not 0 <= seq < len(plan):
            self._idle()
            return [OutAck(partner, MavMissionResult.INVALID_SEQUENCE, mtype)]
        if self._transfer is not None:
            self._transfer.last_recv_s = t_s
        item = plan[seq]
        if mtype == MavMissionType.MISSION and seq == self.current_seq:
            item = replace(item, current=1)
        return [OutItem(partner, item)]

    def on_ack(self, partner: Partner, mission_type: int) -> list[Out]:
        tr = self._transfer
        if self.state == State.SENDING and tr is not None and tr.partner == partner:
            self._idle()
        return []

    # ------------------------------------------------------------------ clear
    def on_clear_all(self, partner: Partner, mission_type: int) -> list[Out]:
        if self.state == State.RECEIVING:
            return [OutAck(partner, MavMissionResult.ERROR, mission_type)]
        types = PLAN_TYPES if mission_type == MavMissionType.ALL else (_plan_type(mission_type),)
        if None in types:
            return [OutAck(partner, MavMissionResult.UNSUPPORTED, mission_type)]
        self._idle()
        out: list[Out] = []
        for mtype in types:
            out += self._replace(mtype, ())  # type: ignore[arg-type]
        return out + [OutAck(partner, MavMissionResult.ACCEPTED, mission_type)]

    # ------------------------------------------------------------------ time
    def tick(self, t_s: float) -> list[Out]:
        tr = self._transfer
        if self.state == State.IDLE or tr is None:
            return []
        if t_s - tr.last_recv_s > PROTOCOL_TIMEOUT_S:
            self._idle()
            return [OutText("Operation timeout")]
        if self.state == State.RECEIVING and t_s - tr.last_sent_s > RETRY_TIMEOUT_S:
            tr.last_sent_s = t_s
            return [OutRequest(tr.partner, len(tr.items), tr.mission_type)]
        return []

    # ------------------------------------------------------------------ helpers
    def _idle(self) -> None:
        self.state = State.IDLE
        self._transfer = None

    def _replace(self, mtype: MavMissionType, items: tuple[MissionItem, ...]) -> list[Out]:
        self.plans[mtype] = tuple(replace(it, seq=k, mission_type=int(mtype)) for k, it in enumerate(items))
        self._uploads += 1
        # an opaque id that changes with every upload (MISSION_CURRENT/MISSION_ACK opaque ids)
        self.plan_ids[mtype] = 0 if not items else (hash((self._uploads, mtype, items)) & 0x7FFFFFFF) or 1
        if mtype == MavMissionType.MISSION:
            self.current_seq = 0
        return [PlanChanged(mtype)]


def _plan_type(mission_type: int) -> MavMissionType | None:
    try:
        mtype = MavMissionType(int(mission_type))
    except ValueError:
        return None
    return mtype if mtype in PLAN_TYPES else None
