"""Push one vehicle out of its fence while no GCS runs: the GCS-kill fault's fence check.

``FencePusher`` stands where the dead GCS stood (the vehicle's API port), streams OFFBOARD
velocity setpoints at the vehicle that point out of the fence, asks for OFFBOARD again whenever
the vehicle drops out of it before its fence acted (a data-link-loss hold may come first), and
watches for the vehicle's own fence reaction: a STATUSTEXT naming the geofence and a mode other
than OFFBOARD while the stream still runs. It sends no GCS heartbeat. pymavlink is the codec.
"""

from __future__ import annotations

import asyncio
import math
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from gcs.frames import GeoPoint, geodetic_to_ned
from px4_contract import FlightMode

__all__ = ["FencePusher", "PushOutcome"]

_VELOCITY_ONLY = 0b0000_1001_1100_0111  # position, acceleration and yaw rate ignored


@dataclass
class PushOutcome:
    fence_text: str = ""  # the vehicle's STATUSTEXT about its geofence ("" if none came)
    mode_after: str = ""  # the mode it chose, seen in HEARTBEATs while still pushed
    world_at_text_ned: tuple[float, float, float] | None = None
    max_east_m: float = -math.inf
    offboard_requests: int = 0
    stayed_out_of_offboard: bool = False
    notes: list[str] = field(default_factory=list)


class FencePusher(asyncio.DatagramProtocol):
    def __init__(self, sysid: int, port: int, reference: GeoPoint, *, east_m_s: float = 10.0,
                 rate_hz: float = 20.0) -> None:
        self.sysid = sysid
        self.port = port
        self.reference = reference
        self.east_m_s = east_m_s
        self.period_s = 1.0 / rate_hz
        self.mav = mavlink.MAVLink(None, srcSystem=191, srcComponent=158)  # an onboard computer, not a GCS
        self.rx = mavlink.MAVLink(None)
        self.rx.robust_parsing = True
        self.transport: asyncio.DatagramTransport | None = None
        self.addr: tuple[str, int] | None = None
        self.mode: int | None = None
        self.world_ned: tuple[float, float, float] | None = None
        self.texts: list[str] = []
        self.heartbeats = 0
        self._closed = asyncio.Event()

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = transport  # type: ignore[assignment]

    def connection_lost(self, exc: Exception | None) -> None:
        self._closed.set()  # the socket is closed now: the new GCS may bind the port

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        for msg in self.rx.parse_buffer(data) or []:
            if msg.get_srcSystem() != self.sysid or isinstance(msg, mavlink.MAVLink_bad_data):
                continue
            self.addr = addr
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                self.mode = int(msg.custom_mode)
                self.heartbeats += 1
            elif kind == "STATUSTEXT":
                self.texts.append(msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace"))
            elif kind == "GLOBAL_POSITION_INT":
                ned = geodetic_to_ned(msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3, self.reference)
                self.world_ned = (float(ned[0]), float(ned[1]), float(ned[2]))

    def _send(self, msg: mavlink.MAVLink_message) -> None:
        if self.transport is not None and self.addr is not None:
            self.transport.sendto(msg.pack(self.mav), self.addr)
            self.mav.seq = (self.mav.seq + 1) % 256

    def _setpoint(self) -> None:
        self._send(mavlink.MAVLink_set_position_target_local_ned_message(
            0, self.sysid, 1, 1, _VELOCITY_ONLY, 0, 0, 0, 0.0, self.east_m_s, 0.0, 0, 0, 0, math.pi / 2, 0))

    def _request_offboard(self) -> None:
        m = FlightMode.OFFBOARD
        self._send(mavlink.MAVLink_command_long_message(self.sysid, 1, 176, 0, 1, int(m.main), int(m.sub), 0, 0, 0, 0))

    async def push(self, timeout_s: float = 40.0, hold_after_s: float = 1.0) -> PushOutcome:
        """Bind, push until the vehicle's fence acts (or ``timeout_s`` of wall time), keep pushing
        ``hold_after_s`` more to see it stay out of OFFBOARD, close."""
        loop = asyncio.get_running_loop()
        await loop.create_datagram_endpoint(lambda: self, local_addr=("127.0.0.1", self.port))
        out = PushOutcome()
        try:
            t_end = time.monotonic() + timeout_s
            next_request = 0.0
            acted_at: float | None = None
            seen = 0
            while time.monotonic() < t_end:
                self._setpoint()
                if self.world_ned is not None:
                    out.max_east_m = max(out.max_east_m, self.world_ned[1])
                fence_texts = [t for t in self.texts if "geofence" in t]
                now = time.monotonic()
                if fence_texts and acted_at is None:
                    acted_at = now
                    out.fence_text = fence_texts[0]
                    out.world_at_text_ned = self.world_ned
                    seen = self.heartbeats
                if acted_at is None and self.mode != FlightMode.OFFBOARD and now >= next_request:
                    self._request_offboard()
                    out.offboard_requests += 1
                    next_request = now + 0.5
                if acted_at is not None and now - acted_at > hold_after_s and self.heartbeats > seen:
                    mode = FlightMode(self.mode) if self.mode in set(FlightMode) else None
                    out.mode_after = mode.name if mode is not None else f"custom {self.mode}"
                    out.stayed_out_of_offboard = self.mode != FlightMode.OFFBOARD
                    break
                await asyncio.sleep(self.period_s)  # pacing a setpoint stream
            else:
                out.notes.append(f"no fence reaction within {timeout_s} s; texts: {self.texts[-3:]}")
        finally:
            if self.transport is not None:
                self.transport.close()
                async with asyncio.timeout(5.0):
                    await self._closed.wait()
        return out
