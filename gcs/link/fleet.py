"""The per-vehicle telemetry record (mutable, link-internal) and the ``Fleet`` snapshot (frozen
arrays indexed by slot, what everyone else reads).

Positions in the snapshot are in the *world* NED frame (aligned, see ``alignment``); the raw
local NED position each vehicle reported is kept beside it. Unknown values are NaN.
"""

from __future__ import annotations

import math
from collections import deque
from operator import attrgetter
from dataclasses import dataclass, field

import numpy as np

from gcs.frames import GeoPoint, LocalFrameAlignment
from gcs.link._fleet_kernel import gather_fleet
from gcs.link.enums import MavLandedState
from gcs.link.position_time import BootClock
from gcs.link.transport import Address, Endpoint, PortRole
from px4_contract import FlightMode, flight_mode_from_custom

__all__ = ["Fleet", "FleetTable", "LinkStats", "PeerLink", "VehicleRecord"]


class LinkStats:
    """Sequence-gap packet-loss counter for one peer (one sender on one socket), with a recent
    window (two half-windows swapped every ``window_s``) and interleaving detection."""

    __slots__ = ("_win", "_win_start", "backwards", "last_seq", "lost", "received", "window_s")

    def __init__(self, window_s: float = 5.0) -> None:
        self.last_seq: int | None = None
        self.received = 0
        self.lost = 0
        self._win = [[0, 0], [0, 0]]  # [previous, current] x [received, lost]
        self._win_start = 0.0
        self.window_s = window_s
        self.backwards: deque[float] = deque(maxlen=8)  # times the sequence jumped back

    REORDER_WINDOW = 16  # a packet at most this far behind the newest is late, not a second sender

    def update(self, seq: int, t_s: float) -> None:
        if t_s - self._win_start >= self.window_s:
            self._win = [self._win[1], [0, 0]]
            self._win_start = t_s
        cur = self._win[1]
        if self.last_seq is not None:
            gap = (seq - self.last_seq - 1) % 256
            if gap == 255:  # the same sequence number again: the network duplicated a datagram
                return
            if gap >= 128:
                back = (self.last_seq - seq) % 256
                if back <= self.REORDER_WINDOW:  # late (overtaken): counted lost before, it was not
                    self.received += 1
                    cur[0] += 1
                    if self.lost > 0:
                        self.lost -= 1
                        win = cur if cur[1] > 0 else self._win[0]
                        win[1] = max(0, win[1] - 1)
                    return
                # far back: a second sender behind this address, or a restart
                self.backwards.append(t_s)
            else:
                self.lost += gap
                cur[1] += gap
        self.last_seq = seq
        self.received += 1
        cur[0] += 1

    def recent_loss(self) -> float:
        rx = self._win[0][0] + self._win[1][0]
        lost = self._win[0][1] + self._win[1][1]
        return lost / (rx + lost) if rx + lost else 0.0

    def interleaving(self, t_s: float, within_s: float = 3.0, count: int = 3) -> bool:
        """Several backward jumps lately: two senders share this address and sysid."""
        return sum(1 for t in self.backwards if t_s - t <= within_s) >= count


@dataclass(slots=True)
class PeerLink:
    """One way of reaching a vehicle: a socket (endpoint) and the vehicle's source address."""

    endpoint: Endpoint
    addr: Address
    codec: object  # gcs.link.codec.Codec (untyped here to keep this module codec-free)
    stats: LinkStats = field(default_factory=LinkStats)
    last_heard_s: float = -math.inf
    last_heartbeat_s: float = -math.inf

    @property
    def role(self) -> PortRole:
        return self.endpoint.role


TELEMETRY_OK_AFTER_S = 1.0  # after a refused position, this long without another before it is believed again


@dataclass(slots=True)
class VehicleRecord:
    """What the link knows about one sysid. Updated from ``datagram_received``; never shared."""

    sysid: int
    first_heard_s: float
    links: dict[tuple[int, Address], PeerLink] = field(default_factory=dict)
    custom_mode: int = 0
    base_mode: int = 0
    system_status: int = 0
    mav_type: int = 0
    autopilot: int = 0
    armed: bool = False
    landed_state: int = MavLandedState.UNDEFINED
    pos_local_ned: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    vel_local_ned: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    pos_t_s: float = -math.inf  # the position's own time (its time_boot_ms) on the link clock
    boot_clock: BootClock = field(default_factory=BootClock)  # the vehicle's boot time -> link clock
    stale_positions: int = 0  # LOCAL_POSITION_NEDs refused as older than the one held (reordered)
    global_deg_m: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))  # lat, lon, alt AMSL
    relative_alt_m: float = math.nan
    heading_deg: float = math.nan
    attitude_rpy_rad: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    battery_voltage_v: float = math.nan
    battery_remaining_pct: float = math.nan
    home: GeoPoint | None = None
    home_local_ned: np.ndarray | None = None
    origin: GeoPoint | None = None
    origin_from: str = ""  # "GPS_GLOBAL_ORIGIN" or "HOME_POSITION"
    alignment: LocalFrameAlignment | None = None
    rot_flat: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)  # alignment.rotation, row-major
    yaw_offset_rad: float = 0.0  # world yaw -> local yaw
    last_heartbeat_s: float = -math.inf
    last_heard_s: float = -math.inf
    duplicate: bool = False
    duplicate_reason: str = ""
    # offboard stream
    streaming: bool = False
    stream_started_s: float = math.nan
    setpoint_vel_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)  # world frame
    setpoint_yaw_rad: float = math.nan
    setpoint_set_s: float = -math.inf
    setpoint_sent_s: float = -math.inf
    setpoints_sent: int = 0
    # until when a mode change out of OFFBOARD is this GCS's own doing (a LAND, RTL, HOLD, ... it
    # sent): such a change is no OFFBOARD loss. Link clock; -inf when nothing was asked
    mode_change_ours_until_s: float = -math.inf
    leave_requests: int = 0  # mode-changing commands sent that may take it out of OFFBOARD
    statustext: deque[str] = field(default_factory=lambda: deque(maxlen=10))
    bad_messages: int = 0  # decoded but refused (values out of range)
    telemetry_bad_s: float = -math.inf  # when a LOCAL_POSITION_NED was last refused (non-finite, absurd)
    errors_comm: int = 0  # SYS_STATUS.errors_comm: frames the vehicle itself dropped
    signed: bool = False  # the last frame from this vehicle carried a valid signature
    primary_peer: PeerLink | None = None  # cached primary(): refreshed at 10 Hz and on new peers

    @property
    def flight_mode(self) -> FlightMode | None:
        return flight_mode_from_custom(self.custom_mode)

    def primary(self, now_s: float, lost_after_s: float) -> PeerLink | None:
        """The link to command over: an API link heard recently, else a GCS link heard recently,
        else whichever was heard last."""
        best: PeerLink | None = None
        for peer in self.links.values():
            alive = now_s - peer.last_heard_s < lost_after_s
            key = (alive, peer.role == PortRole.API, peer.last_heard_s)
            if best is None or key > (now_s - best.last_heard_s < lost_after_s, best.role == PortRole.API,
                                      best.last_heard_s):
                best = peer
        return best


@dataclass(frozen=True, slots=True, eq=False)
class Fleet:
    """A snapshot of every vehicle the link has heard, one row per slot (slots sorted by sysid).

    ``link_ok``: a HEARTBEAT within ``lost_after_s``. ``healthy`` adds: aligned into the world
    frame, not a duplicate, no refused position lately (``telemetry_ok``). ``in_offboard``: the last HEARTBEAT said OFFBOARD.
    """

    t_s: float
    sysid: np.ndarray  # (N,) int
    custom_mode: np.ndarray  # (N,) int: HEARTBEAT.custom_mode (px4_contract.FlightMode values)
    armed: np.ndarray  # (N,) bool
    landed_state: np.ndarray  # (N,) int MavLandedState
    pos_ned: np.ndarray  # (N,3) world NED, m (NaN until aligned)
    vel_ned: np.ndarray  # (N,3) world NED, m/s
    pos_local_ned: np.ndarray  # (N,3) each vehicle's own local NED, m
    global_deg_m: np.ndarray  # (N,3) lat deg, lon deg, alt m AMSL
    home_deg_m: np.ndarray  # (N,3)
    origin_deg_m: np.ndarray  # (N,3)
    attitude_rpy_rad: np.ndarray  # (N,3)
    battery_voltage_v: np.ndarray  # (N,)
    battery_remaining_pct: np.ndarray  # (N,)
    last_heard_s: np.ndarray  # (N,) clock time of the last packet
    last_heartbeat_s: np.ndarray  # (N,)
    packet_loss: np.ndarray  # (N,) recent fraction lost (sequence gaps), primary link
    setpoint_age_s: np.ndarray  # (N,) since the loop last set this vehicle's setpoint (inf: never)
    streaming: np.ndarray  # (N,) bool: offboard setpoints are being sent
    link_ok: np.ndarray  # (N,) bool
    aligned: np.ndarray  # (N,) bool
    duplicate: np.ndarray  # (N,) bool
    rx_rejected: np.ndarray  # (N,) int: frames from this vehicle's addresses our parser refused (CRC, signature)
    vehicle_rx_rejected: np.ndarray  # (N,) int: what the vehicle reports it refused (SYS_STATUS.errors_comm)
    signed: np.ndarray  # (N,) bool: its frames arrive with a valid MAVLink-2 signature
    # (N,) bool: no position refused for TELEMETRY_OK_AFTER_S (None in hand-built tables: all believed)
    telemetry_ok: np.ndarray | None = None
    # (N,) the time of each position, the vehicle's own stamp on the link clock (-inf: none yet;
    # gcs/link/position_time.py). None in hand-built tables: every position taken as of ``t_s``
    pos_t_s: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.sysid.shape[0])

    @property
    def in_offboard(self) -> np.ndarray:
        return self.custom_mode == int(FlightMode.OFFBOARD)

    @property
    def healthy(self) -> np.ndarray:
        ok = self.link_ok & self.aligned & ~self.duplicate
        return ok & self.telemetry_ok if self.telemetry_ok is not None else ok

    def position_age_s(self) -> np.ndarray:
        """(N,) how old each position is at ``t_s``, by the vehicle's own stamp (never below 0;
        0 where no position has come yet)."""
        if self.pos_t_s is None:
            return np.zeros(self.n)
        known = np.isfinite(self.pos_t_s)
        return np.where(known, np.maximum(self.t_s - np.where(known, self.pos_t_s, self.t_s), 0.0), 0.0)

    def slot_of(self, sysid: int) -> int:
        hits = np.nonzero(self.sysid == sysid)[0]
        if not len(hits):
            raise KeyError(f"sysid {sysid} not in fleet")
        return int(hits[0])

    def mode_name(self, slot: int) -> str:
        mode = flight_mode_from_custom(int(self.custom_mode[slot]))
        return mode.name if mode is not None else f"custom:{int(self.custom_mode[slot]):#x}"

    @staticmethod
    def empty(t_s: float = 0.0) -> Fleet:
        return FleetTable().build({}, t_s, 1.5)


_SYSIDS = 256  # MAVLink sysids 0..255: one row each

_FLOATS = attrgetter("battery_voltage_v", "battery_remaining_pct", "last_heard_s", "last_heartbeat_s",
                     "setpoint_set_s", "telemetry_bad_s", "pos_t_s")
_FLAGS = attrgetter("armed", "streaming", "duplicate", "signed")
_INTS = attrgetter("custom_mode", "landed_state", "errors_comm")


class FleetTable:
    """The link's per-vehicle arrays, one row per sysid, so that a :class:`Fleet` is a few
    gathers rather than a Python loop over records.

    A record made by :meth:`new_record` holds *views* of its rows as ``pos_local_ned``,
    ``vel_local_ned``, ``attitude_rpy_rad`` and ``global_deg_m``: the telemetry handlers write
    into them in place, as they always have, and the table sees it. The frame alignment and
    home change rarely and are copied in by :meth:`set_alignment` and :meth:`set_home`. The
    remaining scalars are read from the records in one C-level pass (``attrgetter``).
    """

    def __init__(self) -> None:
        nan3 = np.full((_SYSIDS, 3), np.nan)
        self.pos_local = nan3.copy()
        self.vel_local = nan3.copy()
        self.attitude = nan3.copy()
        self.global_deg_m = nan3.copy()
        self.home = nan3.copy()
        self.origin = nan3.copy()
        self.offset = nan3.copy()
        self.rot = np.tile(np.eye(3), (_SYSIDS, 1, 1))
        self.yaw_offset = np.zeros(_SYSIDS)  # world yaw -> local yaw, rad
        self.aligned = np.zeros(_SYSIDS, dtype=bool)

    def new_record(self, sysid: int, first_heard_s: float) -> VehicleRecord:
        """A fresh record for ``sysid`` whose telemetry arrays are this table's rows (reset)."""
        for a in (self.pos_local, self.vel_local, self.attitude, self.global_deg_m, self.home, self.origin,
                  self.offset):
            a[sysid] = np.nan
        self.rot[sysid] = np.eye(3)
        self.yaw_offset[sysid] = 0.0
        self.aligned[sysid] = False
        return VehicleRecord(sysid=sysid, first_heard_s=first_heard_s, pos_local_ned=self.pos_local[sysid],
                             vel_local_ned=self.vel_local[sysid], attitude_rpy_rad=self.attitude[sysid],
                             global_deg_m=self.global_deg_m[sysid])

    def set_alignment(self, rec: VehicleRecord) -> None:
        """Copy the record's origin and frame alignment into its row."""
        s = rec.sysid
        self.origin[s] = _geo_row(rec.origin)
        if rec.alignment is None:
            self.rot[s] = np.eye(3)
            self.offset[s] = np.nan
            self.yaw_offset[s] = 0.0
            self.aligned[s] = False
        else:
            self.rot[s] = np.asarray(rec.rot_flat, dtype=float).reshape(3, 3)
            self.offset[s] = rec.alignment.offset_ned
            self.yaw_offset[s] = rec.yaw_offset_rad
            self.aligned[s] = True

    def set_home(self, rec: VehicleRecord) -> None:
        self.home[rec.sysid] = _geo_row(rec.home)

    def build(self, vehicles: dict[int, VehicleRecord], now_s: float, lost_after_s: float) -> Fleet:
        """The snapshot of ``vehicles`` (sysid -> record made by :meth:`new_record`)."""
        ids = sorted(vehicles)
        n = len(ids)
        recs = [vehicles[s] for s in ids]
        idx = np.array(ids, dtype=np.intp)
        pos_local, vel_local, pos_world, vel_world, glob, home, origin, att, aligned = gather_fleet(
            idx, self.pos_local, self.vel_local, self.rot, self.offset, self.aligned, self.global_deg_m, self.home,
            self.origin, self.attitude)
        floats = np.array([_FLOATS(r) for r in recs], dtype=float).reshape(n, 7)
        flags = np.array([_FLAGS(r) for r in recs], dtype=bool).reshape(n, 4)
        ints = np.array([_INTS(r) for r in recs], dtype=np.int64).reshape(n, 3)
        # the primary link's loss and what our parser refused from the vehicle's addresses
        loss = np.empty(n)
        rejected = np.zeros(n, dtype=np.int64)
        for k, r in enumerate(recs):
            peer = r.primary_peer or r.primary(now_s, lost_after_s)
            loss[k] = peer.stats.recent_loss() if peer is not None else math.nan
            for p in r.links.values():
                rejected[k] += p.codec.refused  # type: ignore[attr-defined]
        last_heartbeat = floats[:, 3]
        set_s = floats[:, 4]
        streaming = flags[:, 1]
        age = np.where(streaming & np.isfinite(set_s), now_s - set_s, np.inf)  # (a finite now: no invalid op)
        link_ok = now_s - last_heartbeat < lost_after_s
        telemetry_ok = now_s - floats[:, 5] >= TELEMETRY_OK_AFTER_S
        sysid = idx.astype(np.int64)
        arrays = [pos_local, vel_local, pos_world, vel_world, glob, home, origin, att, floats, flags, ints, aligned,
                  rejected, loss, age, link_ok, telemetry_ok, sysid]
        for a in arrays:
            a.setflags(write=False)
        return Fleet(
            t_s=now_s, sysid=sysid, custom_mode=ints[:, 0], armed=flags[:, 0], landed_state=ints[:, 1],
            pos_ned=pos_world, vel_ned=vel_world, pos_local_ned=pos_local, global_deg_m=glob, home_deg_m=home,
            origin_deg_m=origin, attitude_rpy_rad=att, battery_voltage_v=floats[:, 0],
            battery_remaining_pct=floats[:, 1], last_heard_s=floats[:, 2], last_heartbeat_s=last_heartbeat,
            packet_loss=loss, setpoint_age_s=age, streaming=streaming, link_ok=link_ok, aligned=aligned,
            duplicate=flags[:, 2], rx_rejected=rejected, vehicle_rx_rejected=ints[:, 2], signed=flags[:, 3],
            telemetry_ok=telemetry_ok, pos_t_s=floats[:, 6],
        )


def _geo_row(g: GeoPoint | None) -> tuple[float, float, float]:
    return (g.lat_deg, g.lon_deg, g.alt_m) if g is not None else (math.nan, math.nan, math.nan)
