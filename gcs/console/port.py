"""The console's one way into the loop: a ``LoopPort``.

``GcsPort`` runs a ``gcs.loop.Gcs`` (and, for ``--embedded``, the vehicles process) on an asyncio
loop of its own in a background thread, so that the UI thread's rendering never sits between two
ticks. The UI reads the latest snapshot (a one-slot buffer: a slow reader skips to the newest) and
sends commands, which are handed to the loop thread with ``call_soon_threadsafe`` /
``run_coroutine_threadsafe``. Events are kept in a bounded ring the UI drains.

Quit policy (docs/console.md): ``close()`` first applies ``on_quit`` to every vehicle that is
armed and not on the ground ("land": LAND; "hold": HOLD; "none": nothing), waits for the ACKs
(bounded), then closes the loop and the link, then stops the embedded vehicles' process group.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import sys
import threading
from collections import deque
from collections.abc import Awaitable, Callable
from typing import Any

from gcs.loop import Gcs, GroupResult, LoopSnapshot
from gcs.loop.lockstep import LockstepClock
from gcs.loop.quit import apply_quit_policy
from gcs.loop.vehicles_proc import VehicleLaunchError, VehiclesProcess
from gcs.types import CouzinParams, Tuning

from .port_api import ACTIONS, ConsoleEvent, PortStatus
from .port_config import GcsPortConfig

__all__ = ["GcsPort"]


class _Stopped(Exception):
    """Quitting began while the port was still starting."""


SWITCH_INTERVAL_S = 0.001


class GcsPort:
    """A Gcs on its own thread and event loop; see the module docstring."""

    def __init__(self, config: GcsPortConfig) -> None:
        self.config = config
        self.environment = config.environment
        self.source = config.source
        self.run_dir = config.run_dir
        self.status = PortStatus.STARTING
        self.status_detail = ""
        self._gcs: Gcs | None = None
        self._vehicles: VehiclesProcess | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._stop: asyncio.Event | None = None
        self._started = threading.Event()
        self._done = threading.Event()
        self._settled = threading.Event()  # READY, FAILED or CLOSED reached
        self._latest: LoopSnapshot | None = None
        self._events: deque[ConsoleEvent] = deque(maxlen=5000)
        self._events_lock = threading.Lock()
        self.quit_result: GroupResult | None = None
        self.tick_times: list[tuple[int, float, float]] | None = None  # (tick, t_s, compute_s), for benchmarks

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        # The loop thread and the UI thread share the GIL. By default a thread that wants it
        # waits up to 5 ms for the holder to let go, on every socket call of a tick; 1 ms keeps a
        # busy UI from stretching the loop's ticks (see docs/console.md, bench console).
        sys.setswitchinterval(min(sys.getswitchinterval(), SWITCH_INTERVAL_S))
        self._thread = threading.Thread(target=self._thread_main, name="swarmgcs-loop", daemon=True)
        self._thread.start()
        self._started.wait(10.0)

    def _thread_main(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # the UI shows it; the thread must not die silently
            self._fail(f"{type(exc).__name__}: {exc}")
        finally:
            if self.status != PortStatus.FAILED:
                self.status = PortStatus.CLOSED
            self._settled.set()
            self._done.set()

    def _fail(self, detail: str) -> None:
        self.status = PortStatus.FAILED
        self.status_detail = detail
        self.note("error", detail)
        self._settled.set()

    async def _unless_stopped(self, aw: Awaitable[Any]) -> Any:
        """Await ``aw`` unless quitting starts first; then cancel it and raise ``_Stopped``."""
        assert self._stop is not None
        task = asyncio.ensure_future(aw)
        stop = asyncio.ensure_future(self._stop.wait())
        await asyncio.wait({task, stop}, return_when=asyncio.FIRST_COMPLETED)
        if task.done():
            stop.cancel()
            return task.result()
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
        raise _Stopped

    async def _main(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        self._started.set()
        cfg = self.config
        consumer: asyncio.Future[None] | None = None
        clock: LockstepClock | None = None
        try:
            if cfg.vehicles is not None:
                self.status_detail = f"starting {cfg.vehicles.count} {cfg.vehicles.model} vehicles"
                self.note("vehicles", self.status_detail)
                self._vehicles = VehiclesProcess(cfg.vehicles, ready_timeout_s=cfg.vehicles_timeout_s,
                                                 stderr_path=cfg.vehicles_stderr)
                try:
                    await self._unless_stopped(self._vehicles.start())
                except VehicleLaunchError as exc:
                    self._fail(str(exc))
                    return
                self.note("vehicles", f"{cfg.vehicles.count} vehicles ready")
            if cfg.lockstep is not None:
                clock = LockstepClock(cfg.gcs.speed_factor, host=cfg.lockstep[0], port=cfg.lockstep[1])
                await clock.start()
            gcs = Gcs.open(cfg.gcs, params=cfg.params, environment=cfg.environment, tuning=cfg.tuning,
                           source=cfg.source, clock=clock)
            self._gcs = gcs
            await gcs.start()
            web = None
            try:
                if cfg.web is not None:
                    web = await self._start_web(gcs, cfg)
                self.status = PortStatus.WAITING
                consumer = asyncio.ensure_future(self._consume(gcs))
                if cfg.expect_vehicles:
                    self.status_detail = f"waiting for {cfg.expect_vehicles} vehicles"
                    try:
                        found = await self._unless_stopped(
                            gcs.wait_for_vehicles(cfg.expect_vehicles, timeout_s=cfg.vehicles_timeout_s))
                        self.note("link", f"{len(found)} vehicles heard and aligned")
                        self.note("preflight", (await self._unless_stopped(gcs.preflight_all())).describe())
                    except TimeoutError:
                        self.note("warning", f"not all {cfg.expect_vehicles} vehicles heard within "
                                             f"{cfg.vehicles_timeout_s:.0f} s; carrying on")
                self.status = PortStatus.READY
                self.status_detail = ""
                self._settled.set()
                await self._stop.wait()
                self.status = PortStatus.CLOSING
                await self._apply_quit_policy(gcs)
            finally:
                if consumer is not None:
                    consumer.cancel()
                    await asyncio.gather(consumer, return_exceptions=True)
                if web is not None:
                    await web.close()
                await gcs.close()
        except _Stopped:
            self.note("quit", "quit while starting: nothing was flying")
        finally:
            if clock is not None:
                await clock.close()
            if self._vehicles is not None:
                await self._vehicles.stop()
            if cfg.source is not None:
                with contextlib.suppress(Exception):
                    cfg.source.close()

    async def _start_web(self, gcs: Gcs, cfg: GcsPortConfig) -> Any:
        """Start the browser view on this loop; its URL (and token) go to the log and run dir."""
        from gcs.web.server import start_web
        from gcs.web.tls import TlsFiles, server_context

        assert cfg.web is not None
        source = self.source
        tls = TlsFiles(cfg.web.tls_cert, cfg.web.tls_key) if cfg.web.tls_cert and cfg.web.tls_key else None
        try:
            handle = await start_web(gcs, cfg.web.host, cfg.web.port, environment=cfg.environment,
                                     allow_remote=cfg.web.allow_remote,
                                     pair_provider=(lambda: source.last_pair) if source is not None else None,
                                     operator_kind=source.kind if source is not None else "none",
                                     ssl_context=server_context(tls) if tls is not None else None)
        except (OSError, ValueError) as exc:  # TlsError is a ValueError
            self.note("warning", f"3-D view not started: {exc}")
            return None
        where = handle.url + (f" (token {handle.token})" if handle.token else "")
        if tls is not None:
            where += f" (TLS SHA-256 {tls.fingerprint})"
        self.note("web", f"3-D view at {where}")
        if cfg.run_dir is not None:
            (cfg.run_dir / "web.url").write_text(where + "\n", encoding="utf-8")
        return handle

    async def _consume(self, gcs: Gcs) -> None:
        async for snap in gcs.snapshots():
            self._latest = snap
            if self.tick_times is not None:
                self.tick_times.append((snap.tick, snap.t_s, snap.tick_compute_s))
            if snap.events:
                with self._events_lock:
                    for e in snap.events:
                        self._events.append(ConsoleEvent(e.t_s, int(e.sysid), str(e.kind), e.detail))

    async def _apply_quit_policy(self, gcs: Gcs) -> None:
        policy = self.config.on_quit
        try:
            self.quit_result = await apply_quit_policy(gcs, policy, self.config.quit_timeout_s)
        except TimeoutError:
            self.note("quit", f"{policy} not acknowledged within {self.config.quit_timeout_s} s")
            return
        if self.quit_result is not None:
            self.note("quit", self.quit_result.describe())

    def close(self, timeout_s: float = 30.0) -> None:
        """Apply the quit policy, stop everything, join the thread (bounded)."""
        if self._loop is not None and self._stop is not None and not self._done.is_set():
            with contextlib.suppress(RuntimeError):
                self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(timeout_s)

    async def aclose(self, timeout_s: float = 30.0) -> None:
        """``close`` without blocking the caller's event loop."""
        await asyncio.to_thread(self.close, timeout_s)

    @property
    def closed(self) -> bool:
        return self._done.is_set()

    async def wait_ready(self, timeout_s: float) -> None:
        settled = await asyncio.to_thread(self._settled.wait, timeout_s)
        if not settled:
            raise TimeoutError(f"loop not ready within {timeout_s} s: {self.status} {self.status_detail}")
        if self.status != PortStatus.READY:
            raise RuntimeError(f"loop not ready: {self.status} {self.status_detail}")

    # ------------------------------------------------------------------ reading
    @property
    def gcs(self) -> Gcs | None:
        """The Gcs the thread runs (None before it opens): for headless readers of its counters
        (swarmgcs soak), never to command it; commands go through ``act``."""
        return self._gcs

    def latest(self) -> LoopSnapshot | None:
        return self._latest

    def note(self, kind: str, detail: str, sysid: int = 0) -> None:
        snap = self._latest
        with self._events_lock:
            self._events.append(ConsoleEvent(snap.t_s if snap is not None else 0.0, sysid, kind, detail))

    def drain_events(self) -> list[ConsoleEvent]:
        with self._events_lock:
            out = list(self._events)
            self._events.clear()
        return out

    @property
    def tuning(self) -> Tuning:
        return self.config.tuning

    @property
    def params(self) -> CouzinParams:
        return self.config.params

    # ------------------------------------------------------------------ writing
    def _call(self, fn: Callable[..., Any], *args: Any) -> None:
        if self._loop is None or self._gcs is None:
            raise RuntimeError("the loop is not running yet")
        self._loop.call_soon_threadsafe(fn, *args)

    def set_tuning(self, tuning: Tuning) -> None:
        self.config.tuning = tuning
        if self._gcs is not None:
            self._call(self._gcs.set_tuning, tuning)

    def set_params(self, params: CouzinParams) -> None:
        self.config.params = params
        if self._gcs is not None:
            self._call(self._gcs.set_params, params)

    async def act(self, verb: str, **kwargs: Any) -> GroupResult:
        """Run one group verb of ``Gcs`` on the loop thread; await its per-vehicle result."""
        if verb not in ACTIONS:
            raise ValueError(f"unknown action {verb!r}")
        if self._loop is None or self._gcs is None or self.status != PortStatus.READY:
            raise RuntimeError(f"the loop is not ready ({self.status})")
        coro: Awaitable[GroupResult] = getattr(self._gcs, verb)(**kwargs)
        fut: concurrent.futures.Future[GroupResult] = asyncio.run_coroutine_threadsafe(coro, self._loop)  # type: ignore[arg-type]
        return await asyncio.wrap_future(fut)
