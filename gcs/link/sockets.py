"""The link's sockets: the bound endpoints and one parser (``Codec``) per port and source address.

Every datagram lands in :meth:`Sockets.on_datagram`, which decodes it with that address's parser
and hands each message to ``deliver`` (discovery). On the GCS port of a vehicle that also talks
on its API link, unsigned frames are counted as heard and not parsed.
"""

from __future__ import annotations

from collections.abc import Callable

from gcs.link.codec import Codec, MAVLinkMessage, frame_header
from gcs.link.core import LinkCore
from gcs.link.transport import Address, Endpoint, EndpointFactory, PortRole, UdpEndpoint, drain_ready

__all__ = ["MAX_PARSERS", "POLLED_MAX_DATAGRAMS", "Deliver", "PeerKey", "Sockets"]

# A socket that carried more than this between two polls stays read on arrival (Sockets.poll)
POLLED_MAX_DATAGRAMS = 64

MAX_PARSERS = 1024  # parsers (one per port and source address) before strangers' are dropped

PeerKey = tuple[int, Address]
"""(our port, the remote address): one peer, one parser."""

Deliver = Callable[[MAVLinkMessage, PeerKey, Endpoint, Address, Codec, float], None]


class Sockets:
    def __init__(self, core: LinkCore, factory: EndpointFactory, deliver: Deliver) -> None:
        self._core = core
        self._factory = factory
        self._deliver = deliver
        self.endpoints: list[Endpoint] = []
        self.codecs: dict[PeerKey, Codec] = {}
        self.signing_streams: dict[tuple[int, int, int], int] = {}  # shared by every codec (replays)
        self.strangers_forgotten = 0  # parsers dropped for addresses that never became a vehicle's peer
        self.strangers_rejected = 0  # frames those parsers had refused
        self.rx_datagrams = 0
        self.rx_skipped = 0
        self.rx_messages = 0  # decoded
        self._received_at_poll: dict[int, int] = {}  # port -> UdpEndpoint.received at the last poll

    async def open(self) -> None:
        cfg = self._core.config
        for port, role in cfg.bind_ports():
            try:
                ep = await self._factory(cfg.host, port, role, self.on_datagram)
            except OSError as exc:
                self.close()
                raise OSError(f"cannot bind UDP {cfg.host}:{port} ({role}): {exc.strerror or exc}") from exc
            self.endpoints.append(ep)

    def poll(self, watch: bool) -> None:
        """Read every queued datagram now; then go on reading on readiness only if ``watch``, or
        for a socket that carried more than ``POLLED_MAX_DATAGRAMS`` since the previous poll (a
        port shared by many vehicles: its wake-ups carry many datagrams each anyway, and leaving
        it to the next poll could overrun a receive buffer where the kernel caps ours: Linux's default
        212 992 bytes hold 256 datagrams of 60 bytes on loopback, measured). Endpoints other than plain UDP
        sockets (test and chaos wrappers) are always read on readiness."""
        polled = [ep for ep in self.endpoints if isinstance(ep, UdpEndpoint)]
        drain_ready(polled)
        seen = self._received_at_poll
        for ep in polled:
            busy = ep.received - seen.get(ep.port, 0) > POLLED_MAX_DATAGRAMS
            seen[ep.port] = ep.received
            ep.watch(watch or busy)

    def watch_all(self) -> None:
        """Read every endpoint on readiness again (the default)."""
        for ep in self.endpoints:
            if isinstance(ep, UdpEndpoint):
                ep.watch(True)

    def close(self) -> None:
        for ep in self.endpoints:
            ep.close()
        self.endpoints.clear()

    @property
    def ports(self) -> list[int]:
        return [ep.port for ep in self.endpoints]

    def on_datagram(self, data: bytes, addr: Address, ep: Endpoint) -> None:
        self.rx_datagrams += 1
        core = self._core
        now = core.clock.now()
        key = (ep.port, addr)
        if ep.role == PortRole.GCS and core.config.signing is None:
            # the same vehicle also talks on its API link: count the GCS link as heard, skip parsing
            # (with signing every frame is verified, so that each signing stream stays known)
            hdr = frame_header(data)
            rec = core.vehicles.get(hdr[1]) if hdr is not None else None
            if rec is not None and key in rec.links:
                api_alive = any(p.role == PortRole.API and now - p.last_heard_s < core.config.lost_after_s
                                for p in rec.links.values())
                if api_alive:
                    rec.links[key].last_heard_s = now
                    self.rx_skipped += 1
                    return
        codec = self.codecs.get(key)
        if codec is None:
            if len(self.codecs) >= MAX_PARSERS:
                self.forget_strangers()
            cfg = core.config
            codec = self.codecs[key] = Codec(cfg.system_id, cfg.component_id, cfg.signing, self.signing_streams)
        msgs = codec.decode(data)
        self.rx_messages += len(msgs)
        for msg in msgs:
            self._deliver(msg, key, ep, addr, codec, now)

    def forget_strangers(self) -> None:
        """Drop the parsers of addresses that are no vehicle's peer (junk from many source ports
        must not grow the table without bound); their drop counts are kept in ``strangers_rejected``."""
        in_use = {k for rec in self._core.vehicles.values() for k in rec.links}
        for k in [k for k in self.codecs if k not in in_use]:
            c = self.codecs.pop(k)
            self.strangers_rejected += c.bad_packets + c.signature_rejects
            self.strangers_forgotten += 1
