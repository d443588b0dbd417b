"""A scripted MAVLink "vehicle": for link tests and fault runs, not a vehicle model.

It speaks just enough PX4 to be discovered, aligned, armed, taken off and put in OFFBOARD by our
GCS: HEARTBEAT and LOCAL_POSITION_NED every ``heartbeat_s`` (wall; the position stamped by
``boot_ms`` when set), with ``full_telemetry`` also
ATTITUDE, GLOBAL_POSITION_INT and now and then GPS_GLOBAL_ORIGIN (what a take-off needs to be
confirmed); GPS_GLOBAL_ORIGIN and HOME_POSITION on request; COMMAND_ACKs as its ``Script`` says
(ACCEPTED by default, to the sender, as PX4 does); parameters. It reports whatever ``telemetry``
says: good numbers, NaN, infinities or absurd ones (the bad-telemetry fault). pymavlink is the
codec; it runs in the caller's event loop.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from gcs.frames import GeoPoint
from px4_contract import FlightMode

__all__ = ["TELEMETRY_KINDS", "Script", "ScriptedPeer"]

_MODE_FLAG_CUSTOM = 1
_ARMED = 128
TELEMETRY_KINDS = ("good", "nan", "absurd", "inf")


@dataclass
class Script:
    """How the peer answers: ``drop_first[cmd]`` COMMAND_LONGs are ignored; then it acks with
    ``results[cmd]`` (default ACCEPTED). ``in_progress[cmd]`` sends IN_PROGRESS first."""

    drop_first: dict[int, int] = field(default_factory=dict)
    results: dict[int, int] = field(default_factory=dict)
    in_progress: set[int] = field(default_factory=set)
    answer_origin: bool = True


class ScriptedPeer(asyncio.DatagramProtocol):
    """Sends to the GCS's API port ``gcs_port`` (loopback) from its own port."""

    def __init__(self, sysid: int, gcs_port: int, *, origin: GeoPoint, script: Script | None = None,
                 heartbeat_s: float = 0.1, seq_start: int = 0, pos_ned: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 full_telemetry: bool = False) -> None:
        self.sysid = sysid
        self.gcs_port = gcs_port
        self.origin = origin
        self.script = script or Script()
        self.heartbeat_s = heartbeat_s
        self.full_telemetry = full_telemetry
        self.telemetry = "good"  # one of TELEMETRY_KINDS
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.mav.seq = seq_start
        self.rx = mavlink.MAVLink(None)
        self.rx.robust_parsing = True
        self.transport: asyncio.DatagramTransport | None = None
        self.commands: list[tuple[int, int]] = []  # (command, confirmation)
        self.setpoints: list[mavlink.MAVLink_set_position_target_local_ned_message] = []
        self.gcs_heartbeats = 0
        self.params: dict[str, float] = {"MPC_XY_VEL_MAX": 12.0}
        self.custom_mode = int(FlightMode.POSCTL)
        self.armed = False
        self.pos_ned = list(pos_ned)
        self._task: asyncio.Task[None] | None = None
        self.silent = False
        # what LOCAL_POSITION_NED says of its own time (time_boot_ms); None: 0, "not stamped"
        self.boot_ms: Callable[[], int] | None = None

    async def start(self, local_port: int = 0) -> None:
        loop = asyncio.get_running_loop()
        await loop.create_datagram_endpoint(lambda: self, local_addr=("127.0.0.1", local_port))
        self._task = asyncio.ensure_future(self._beat())

    def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
        if self.transport is not None:
            self.transport.close()

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def send(self, msg: mavlink.MAVLink_message) -> None:
        if self.transport is not None and not self.silent:
            self.transport.sendto(msg.pack(self.mav), ("127.0.0.1", self.gcs_port))
            self.mav.seq = (self.mav.seq + 1) % 256

    def _state(self) -> tuple[list[float], list[float]]:
        if self.telemetry == "nan":
            return [math.nan] * 3, [math.nan] * 3
        if self.telemetry == "inf":
            return [math.inf, -math.inf, 0.0], [0.0, 0.0, math.inf]
        if self.telemetry == "absurd":
            return [3.0e7, -2.0e7, -1.0e6], [4.0e4, 0.0, -9.0e3]
        return list(self.pos_ned), [0.0, 0.0, 0.0]

    def _origin_ints(self) -> tuple[int, int, int]:
        o = self.origin
        return int(o.lat_deg * 1e7), int(o.lon_deg * 1e7), int(o.alt_m * 1e3)

    async def _beat(self) -> None:
        k = 0
        while True:
            base = _MODE_FLAG_CUSTOM | (_ARMED if self.armed else 0)
            self.send(mavlink.MAVLink_heartbeat_message(2, 12, base, self.custom_mode, 4, 3))
            p, v = self._state()
            stamp = self.boot_ms() if self.boot_ms is not None else 0
            self.send(mavlink.MAVLink_local_position_ned_message(stamp, *p, *v))
            if self.full_telemetry:
                lat, lon, _alt = self._origin_ints()
                self.send(mavlink.MAVLink_attitude_message(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
                self.send(mavlink.MAVLink_global_position_int_message(
                    0, lat, lon, int((self.origin.alt_m - self.pos_ned[2]) * 1e3), int(-self.pos_ned[2] * 1e3),
                    0, 0, 0, 0))
                if k % 10 == 0:
                    self.send(mavlink.MAVLink_gps_global_origin_message(*self._origin_ints(), 0))
            k += 1
            await asyncio.sleep(self.heartbeat_s)  # pacing a telemetry stream

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        for msg in self.rx.parse_buffer(data) or []:
            mid = msg.get_msgId()
            if mid == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
                self.gcs_heartbeats += 1
            elif mid == mavlink.MAVLINK_MSG_ID_COMMAND_LONG and msg.target_system == self.sysid:
                self._on_command(msg)
            elif mid == mavlink.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED:
                self.setpoints.append(msg)
            elif mid == mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
                name = msg.param_id
                if name in self.params:
                    self.send(mavlink.MAVLink_param_value_message(name.encode(), self.params[name], 9, 1, 0))
            elif mid == mavlink.MAVLINK_MSG_ID_PARAM_SET:
                self.params[msg.param_id] = msg.param_value
                self.send(mavlink.MAVLink_param_value_message(msg.param_id.encode(), msg.param_value, 9, 1, 0))

    def _on_command(self, msg: mavlink.MAVLink_message) -> None:
        cmd = int(msg.command)
        self.commands.append((cmd, int(msg.confirmation)))
        left = self.script.drop_first.get(cmd, 0)
        if left > 0:
            self.script.drop_first[cmd] = left - 1
            return
        if cmd in self.script.in_progress:
            self.send(mavlink.MAVLink_command_ack_message(cmd, 5, 50, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        result = self.script.results.get(cmd, 0)
        if cmd == mavlink.MAV_CMD_REQUEST_MESSAGE and self.script.answer_origin:
            lat, lon, alt = self._origin_ints()
            if int(msg.param1) == mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
                self.send(mavlink.MAVLink_gps_global_origin_message(lat, lon, alt, 0))
            elif int(msg.param1) == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
                self.send(mavlink.MAVLink_home_position_message(lat, lon, alt, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0))
        if result == 0:
            if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self.armed = msg.param1 == 1
            elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
                self.custom_mode = (int(msg.param2) << 16) | (int(msg.param3) << 24)
            elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF:  # "up" at once, to the asked altitude (8 m if NaN)
                down = -(msg.param7 - self.origin.alt_m) if math.isfinite(msg.param7) else -8.0
                self.pos_ned = [self.pos_ned[0], self.pos_ned[1], down]
                self.custom_mode = int(FlightMode.AUTO_LOITER)
        self.send(mavlink.MAVLink_command_ack_message(cmd, result, 0, 0, msg.get_srcSystem(),
                                                      msg.get_srcComponent()))  # to the sender, as PX4 does
