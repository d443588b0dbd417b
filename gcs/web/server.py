"""The 3-D view's server: the page's static files and one WebSocket, inside the GCS's asyncio loop.

    handle = await start_web(gcs, host="127.0.0.1", port=8765, environment=env)
    print(handle.url)            # with ?token=... when bound beyond loopback
    ...
    await handle.close()

Frames go out at ``rate_hz`` on the server's own timer (the loop ticks at 1/tau, 10 Hz by
default; each frame takes the fleet as it is at that moment and the loop's latest snapshot). Each
page has a one-slot outbox: a slow page skips to the newest frame, it never holds up the loop or
the other pages. Who may connect and steer is ``gcs.web.policy`` (bind, Origin, token, rate); where a control
message goes is ``gcs.web.inputs`` (``xr`` to the WebXR source, ``gamepad`` to the browser
gamepad source); the page's files are ``gcs.web.static_files``. This module runs the server:
its lifecycle, the frame timer and each page's WebSocket.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import ssl
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from aiohttp import WSCloseCode, WSMsgType, web

from gcs.resources import data_path
from gcs.types import ControllerPair, Environment

from .inputs import InputRouter, find_input
from .policy import MAX_CLIENTS, AccessPolicy, RateBucket, is_loopback
from .protocol import (
    MAX_MESSAGE_BYTES,
    ClientMessage,
    ProtocolError,
    calibration_message,
    dumps,
    frame_message,
    parse_client_message,
    scene_message,
)
from .static_files import NOT_BUILT_PAGE, StaticFiles
from .stats import WebStats

__all__ = ["DEFAULT_DIST", "NOT_BUILT_PAGE", "WebServer", "WebServerHandle", "WebStats", "is_loopback", "start_web"]

DEFAULT_DIST = data_path("gcs.web", "static")  # package data, built by scripts/build-web.sh
log = logging.getLogger(__name__)


class _Client:
    def __init__(self, ws: web.WebSocketResponse, authorised: bool) -> None:
        self.ws = ws
        self.authorised = authorised
        self.outbox: str | None = None
        self.wake = asyncio.Event()
        self.bucket = RateBucket()  # control messages per second (policy.MAX_CONTROL_PER_S)

    def offer(self, text: str) -> None:
        self.outbox = text  # one slot: the newest frame replaces an unsent one
        self.wake.set()


class WebServer:
    def __init__(self, gcs: Any, *, host: str = "127.0.0.1", port: int = 8765, token: str | None = None,
                 environment: Environment | None = None, webxr: Any = None, gamepad: Any = None,
                 allow_remote: bool = False, rate_hz: float = 30.0, dist_dir: Path | None = None,
                 pair_provider: Callable[[], ControllerPair | None] | None = None,
                 operator_kind: str | None = None, ssl_context: ssl.SSLContext | None = None) -> None:
        self.policy = AccessPolicy(host, token, allow_remote)  # raises ValueError beyond loopback without allow_remote
        if not 1.0 <= rate_hz <= 120.0:
            raise ValueError(f"rate_hz must be in [1, 120], got {rate_hz!r}")
        self.gcs = gcs
        self.host, self.port = host, port
        self.loopback = self.policy.loopback
        self.token = self.policy.token
        loop_obj = getattr(gcs, "loop", None)
        self.environment = environment if environment is not None else getattr(loop_obj, "environment", Environment())
        src = getattr(loop_obj, "source", None)
        self.webxr = webxr if webxr is not None else find_input(src, "webxr")
        self.gamepad = gamepad if gamepad is not None else find_input(src, "gamepad")
        live_input = "webxr" if self.webxr is not None else "gamepad" if self.gamepad is not None else None
        self.operator_kind = operator_kind or live_input or str(getattr(src, "kind", getattr(src, "name", "none")))
        self.rate_hz = rate_hz
        self.files = StaticFiles(dist_dir if dist_dir is not None else DEFAULT_DIST)
        self.dist_dir = self.files.dist_dir
        self.ssl_context = ssl_context  # HTTPS and WSS (gcs/web/tls.py) when set
        self._pair_provider = pair_provider
        self.stats = WebStats()
        self.inputs = InputRouter(self.stats, self.operator_kind, {"webxr": self.webxr, "gamepad": self.gamepad})
        self._clients: set[_Client] = set()
        self._runner: web.AppRunner | None = None
        self._frame_task: asyncio.Task[None] | None = None
        self._seq = 0
        self.bound_port: int | None = None

    # ------------------------------------------------------------------ lifecycle
    async def start(self) -> None:
        app = web.Application(client_max_size=MAX_MESSAGE_BYTES)
        app.router.add_get("/ws", self._ws_handler)
        self.files.add_routes(app)
        self._runner = web.AppRunner(app, access_log=None, handle_signals=False)
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port, ssl_context=self.ssl_context)
        await site.start()
        addresses = self._runner.addresses  # the bound socket tells the real port when port=0
        self.bound_port = int(addresses[0][1]) if addresses else self.port
        log.info("3-D view on %s", self.url.split("?")[0])
        self._frame_task = asyncio.ensure_future(self._frames())

    async def close(self) -> None:
        if self._frame_task is not None:
            self._frame_task.cancel()
            await asyncio.gather(self._frame_task, return_exceptions=True)
            self._frame_task = None
        for c in list(self._clients):
            with contextlib.suppress(Exception):
                await c.ws.close(code=WSCloseCode.GOING_AWAY, message=b"server stopping")
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        scheme = "https" if self.ssl_context is not None else "http"
        base = f"{scheme}://{host}:{self.bound_port or self.port}/"
        return base + (f"?token={self.token}" if self.token else "")

    @property
    def bundle_built(self) -> bool:
        return self.files.built

    # ------------------------------------------------------------------ frames
    def _pair(self) -> ControllerPair | None:
        if self._pair_provider is not None:
            return self._pair_provider()
        for sink in (self.webxr, self.gamepad):
            if sink is not None and sink.last_pair is not None:
                return sink.last_pair
        loop_obj = getattr(self.gcs, "loop", None)
        return getattr(loop_obj, "last_pair", None)

    def _operator(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.operator_kind, "xr_live": False, "calibration": None, "pad_live": False}
        if self.webxr is not None:
            out["xr_live"] = bool(self.webxr.live)
            out["calibration"] = calibration_message(self.webxr.calibration, self.webxr.last_anchor_ned)
        if self.gamepad is not None:
            out["pad_live"] = bool(self.gamepad.live)
            out["pad"] = {h: self.gamepad.hand_state(h) for h in ("left", "right")}
        return out

    def build_frame(self) -> str:
        snap = self.gcs.snapshot()
        fleet = self.gcs.fleet()
        s = self.stats
        server = {"clients": s.clients, "refused_control": s.refused_control, "malformed": s.malformed,
                  "oversized": s.oversized, "xr_accepted": s.xr_accepted}
        self._seq += 1
        s.frames_built += 1
        return dumps(frame_message(seq=self._seq, snap=snap, fleet=fleet, pair=self._pair(),
                                   operator=self._operator(), server=server))

    async def _frames(self) -> None:
        period = 1.0 / self.rate_hz
        loop = asyncio.get_running_loop()
        next_t = loop.time()
        while True:
            if self._clients:
                text = self.build_frame()
                for c in self._clients:
                    c.offer(text)
            next_t += period
            now = loop.time()
            if next_t < now - period:  # fell behind (a busy loop): no burst to catch up
                next_t = now
            await asyncio.sleep(max(next_t - now, 0.0))  # pacing of the frame timer, not synchronisation

    async def _sender(self, c: _Client) -> None:
        while not c.ws.closed:
            await c.wake.wait()
            c.wake.clear()
            text, c.outbox = c.outbox, None
            if text is None:
                continue
            try:
                await c.ws.send_str(text)
            except (ConnectionError, RuntimeError):
                return
            self.stats.frames_sent += 1

    # ------------------------------------------------------------------ WebSocket
    async def _ws_handler(self, request: web.Request) -> web.StreamResponse:
        if not self.policy.origin_ok(request.headers.get("Origin"), request.host):
            self.stats.refused_origin += 1
            raise web.HTTPForbidden(text="foreign origin")
        if len(self._clients) >= MAX_CLIENTS:
            self.stats.refused_full += 1
            raise web.HTTPServiceUnavailable(text="too many pages")
        ws = web.WebSocketResponse(max_msg_size=MAX_MESSAGE_BYTES, heartbeat=10.0)
        await ws.prepare(request)
        authorised = self.policy.authorised(request.query.get("token"))
        c = _Client(ws, authorised)
        self._clients.add(c)
        self.stats.connections += 1
        self.stats.clients = len(self._clients)
        sender = asyncio.ensure_future(self._sender(c))
        try:
            await ws.send_str(dumps(scene_message(self.environment, self.gcs.params, operator_kind=self.operator_kind,
                                                  control_needs_token=self.policy.control_needs_token,
                                                  authorised=authorised,
                                                  rate_hz=self.rate_hz)))
            c.offer(self.build_frame())
            async for msg in ws:
                if msg.type == WSMsgType.TEXT:
                    await self._on_text(c, msg.data)
                elif msg.type == WSMsgType.BINARY:
                    self.stats.malformed += 1
                    await self._error(c, "malformed", "binary messages are not part of the protocol")
                elif msg.type == WSMsgType.ERROR:
                    if getattr(msg.data, "code", None) == WSCloseCode.MESSAGE_TOO_BIG:  # over max_msg_size
                        self.stats.oversized += 1
                    break
        finally:
            self._clients.discard(c)
            self.stats.clients = len(self._clients)
            c.wake.set()
            sender.cancel()
            await asyncio.gather(sender, return_exceptions=True)
            self.inputs.release_all(owner=c)
        return ws

    async def _error(self, c: _Client, code: str, detail: str) -> None:
        with contextlib.suppress(ConnectionError, RuntimeError):
            await c.ws.send_str(dumps({"type": "error", "code": code, "detail": detail[:200]}))

    async def _on_text(self, c: _Client, text: str) -> None:
        if len(text.encode("utf-8")) > MAX_MESSAGE_BYTES:  # belt and braces: the reader limits frames
            self.stats.oversized += 1
            await c.ws.close(code=WSCloseCode.MESSAGE_TOO_BIG, message=b"message too big")
            return
        try:
            msg = parse_client_message(text)
        except ProtocolError as exc:
            self.stats.malformed += 1
            await self._error(c, exc.code, str(exc))
            return
        await self._dispatch(c, msg)

    async def _dispatch(self, c: _Client, msg: ClientMessage) -> None:
        if msg.type == "ping":
            with contextlib.suppress(ConnectionError, RuntimeError):
                await c.ws.send_str(dumps({"type": "pong", "t_ms": msg.body.get("t_ms") if isinstance(
                    msg.body.get("t_ms"), (int, float)) else None}))
            return
        if msg.type == "auth":
            c.authorised = self.policy.authorised(msg.body.get("token"))
            if not c.authorised:
                self.stats.refused_control += 1
            with contextlib.suppress(ConnectionError, RuntimeError):
                await c.ws.send_str(dumps({"type": "auth", "ok": c.authorised}))
            return
        if msg.is_control and not (c.authorised or self.policy.token_ok(msg.body.get("token"))):
            self.stats.refused_control += 1
            await self._error(c, "unauthorised", f"{msg.type} needs the access token printed at start")
            return
        refusal = self.inputs.handle(c, msg.type, msg.body, c.bucket)
        if refusal is not None:
            await self._error(c, *refusal)


@dataclass
class WebServerHandle:
    """What ``start_web`` returns: where the page is, its token, counters, and ``close()``."""

    server: WebServer

    @property
    def url(self) -> str:
        return self.server.url

    @property
    def port(self) -> int:
        return int(self.server.bound_port or self.server.port)

    @property
    def token(self) -> str | None:
        return self.server.token

    @property
    def bundle_built(self) -> bool:
        return self.server.bundle_built

    def stats(self) -> dict[str, int]:
        return asdict(self.server.stats)

    async def close(self) -> None:
        await self.server.close()


async def start_web(gcs: Any, host: str = "127.0.0.1", port: int = 8765, token: str | None = None, *,
                    environment: Environment | None = None, webxr: Any = None, gamepad: Any = None,
                    allow_remote: bool = False, rate_hz: float = 30.0, dist_dir: Path | None = None,
                    pair_provider: Callable[[], ControllerPair | None] | None = None,
                    operator_kind: str | None = None, ssl_context: ssl.SSLContext | None = None) -> WebServerHandle:
    """Serve the 3-D view for ``gcs`` (a ``gcs.loop.Gcs``) on the running asyncio loop.

    Call it on the loop that runs ``gcs`` (from another thread:
    ``asyncio.run_coroutine_threadsafe(start_web(...), gcs_loop).result()``). ``token`` None:
    none on loopback, a random one beyond it. ``webxr``: the ``WebXRSource`` that ``xr``
    messages feed, ``gamepad``: the ``GamepadSource`` that ``gamepad`` messages feed (None:
    found behind the loop's source when it is one).
    ``port=0`` picks a free port (``handle.port``). ``ssl_context``: serve HTTPS and WSS
    (``gcs.web.tls.server_context``).
    """
    server = WebServer(gcs, host=host, port=port, token=token, environment=environment, webxr=webxr, gamepad=gamepad,
                       allow_remote=allow_remote, rate_hz=rate_hz, dist_dir=dist_dir, pair_provider=pair_provider,
                       operator_kind=operator_kind, ssl_context=ssl_context)
    await server.start()
    return WebServerHandle(server)
