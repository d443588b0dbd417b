"""A scripted MAVLink autopilot for link tests (not a vehicle model): heartbeats, a local
position, origin on request, COMMAND_ACKs by script, parameters. Runs in the test's loop."""

from __future__ import annotations

import asyncio
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from gcs.frames import GeoPoint
from px4_contract import FlightMode


@dataclass
class Script:
    """How the peer answers: ``drop_first[cmd]`` COMMAND_LONGs are ignored; then it acks with
    ``results[cmd]`` (default ACCEPTED). ``in_progress[cmd]`` sends IN_PROGRESS first."""

    drop_first: dict[int, int] = field(default_factory=dict)
    results: dict[int, int] = field(default_factory=dict)
    in_progress: set[int] = field(default_factory=set)
    answer_origin: bool = True


class ScriptedPeer(asyncio.DatagramProtocol):
    def __init__(self, sysid: int, gcs_port: int, *, origin: GeoPoint, script: Script | None = None,
                 heartbeat_s: float = 0.1, seq_start: int = 0) -> None:
        self.sysid = sysid
        self.gcs_port = gcs_port
        self.origin = origin
        self.script = script or Script()
        self.heartbeat_s = heartbeat_s
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.mav.seq = seq_start
        self.rx = mavlink.MAVLink(None)
        self.transport: asyncio.DatagramTransport | None = None
        self.commands: list[tuple[int, int]] = []  # (command, confirmation)
        self.setpoints: list[object] = []
        self.gcs_heartbeats = 0
        self.params: dict[str, float] = {"MPC_XY_VEL_MAX": 12.0}
        self.custom_mode = int(FlightMode.POSCTL)
        self.armed = False
        self.pos_ned = (0.0, 0.0, 0.0)
        self._task: asyncio.Task[None] | None = None
        self.silent = False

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

    async def _beat(self) -> None:
        while True:
            base = (128 if self.armed else 0) | 1
            self.send(mavlink.MAVLink_heartbeat_message(2, 12, base, self.custom_mode, 4, 3))
            n, e, d = self.pos_ned
            self.send(mavlink.MAVLink_local_position_ned_message(0, n, e, d, 0.0, 0.0, 0.0))
            await asyncio.sleep(self.heartbeat_s)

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
            o = self.origin
            lat, lon, alt = int(o.lat_deg * 1e7), int(o.lon_deg * 1e7), int(o.alt_m * 1e3)
            if int(msg.param1) == mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
                self.send(mavlink.MAVLink_gps_global_origin_message(lat, lon, alt, 0))
            elif int(msg.param1) == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
                self.send(mavlink.MAVLink_home_position_message(lat, lon, alt, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0))
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and result == 0:
            self.armed = msg.param1 == 1
        if cmd == mavlink.MAV_CMD_DO_SET_MODE and result == 0:
            self.custom_mode = (int(msg.param2) << 16) | (int(msg.param3) << 24)
        self.send(mavlink.MAVLink_command_ack_message(cmd, result, 0, 0, msg.get_srcSystem(),
                                                      msg.get_srcComponent()))  # to the sender, as PX4 does
