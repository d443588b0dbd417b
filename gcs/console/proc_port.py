"""``ProcessPort``: the loop in a child process, so the UI cannot take a tick's time.

A ``GcsPort`` in one process shares the GIL with the UI thread: a busy or pre-empted UI thread
can hold a tick up. Here the child process runs the ``GcsPort`` (its loop on a thread of the
child's own), and a small server in the child's main thread talks to the console over a pipe:

    child -> console   ("snap", LoopSnapshot, events, last_pair, status, detail)   at most one per tick
                       ("result", id, GroupResult | None, error)                 per group action
                       ("closed", quit_result, status, detail)                   once, at the end
    console -> child   ("tuning", Tuning) ("params", CouzinParams) ("act", id, verb, kwargs)
                       ("hand", method, args, kwargs)  (keyboard operator) ("close",)

``verb`` is one of ``port_api.ACTIONS`` (a ``Gcs`` verb); one-vehicle actions pass ``sysids=[s]`` in
``kwargs`` (leave/rejoin the swarm too: the exclusion lives in the child's loop).

Snapshots only replace each other on the console's side (a latest-value slot). If the console
dies, the pipe closes and the child applies the quit policy and stops the vehicles by itself.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import multiprocessing as mp
import os
import signal
import sys
import threading
from collections import deque
from multiprocessing.connection import Connection
from typing import Any

from gcs import logs
from gcs.loop import GroupResult, LoopSnapshot
from gcs.types import CouzinParams, Tuning

from .port import GcsPort
from .port_api import PortStatus
from .port_config import GcsPortConfig, SourceTap

__all__ = ["ProcessPort"]

HAND_METHODS = ("move", "rotate", "engage", "toggle", "reset")


class _HandProxy:
    """Stands in for the keyboard source in the console: each call goes to the child."""

    def __init__(self, port: ProcessPort) -> None:
        self._port = port

    def __getattr__(self, name: str) -> Any:
        if name not in HAND_METHODS:
            raise AttributeError(name)

        def call(*args: Any, **kwargs: Any) -> None:
            self._port._send(("hand", name, args, kwargs))
        return call


def _child_main(conn: Connection, cfg: GcsPortConfig) -> None:
    # a closed terminal or ctrl+c reaches the whole process group: the console decides, and if
    # it is gone the pipe closes; SIGTERM stops like "close"
    stop = threading.Event()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    if cfg.run_dir is not None:  # keep warnings and tracebacks out of the console's terminal
        err = open(cfg.run_dir / "loop.stderr", "a", encoding="utf-8", buffering=1)  # noqa: SIM115
        os.dup2(err.fileno(), 2)
        sys.stderr = err
    logs.setup(stderr=cfg.run_dir is None)  # the parent's --log-level and run log (SWARMGCS_LOG_*)
    source = None
    if cfg.operator is not None and cfg.operator.get("kind", "none") != "none":
        from vr_input import make_source

        source = SourceTap(make_source(cfg.operator, environment=cfg.environment, seed=cfg.seed),
                           cfg.operator["kind"], record=cfg.record_inputs, header=cfg.record_header)
    port = GcsPort(dataclasses.replace(cfg, source=source))
    port.start()
    send_lock = threading.Lock()

    def send(msg: tuple[Any, ...]) -> None:
        with send_lock, contextlib.suppress(OSError, BrokenPipeError):
            conn.send(msg)

    last_tick = -1
    last_status: tuple[str, str] = ("", "")
    try:
        while not stop.is_set():
            if conn.poll(0.02):
                try:
                    msg = conn.recv()
                except (EOFError, OSError):
                    break  # the console went away: quit policy, then stop
                kind = msg[0]
                if kind == "close":
                    break
                if kind == "tuning":
                    port.set_tuning(msg[1])
                elif kind == "params":
                    port.set_params(msg[1])
                elif kind == "hand" and source is not None and source.kind == "keyboard":
                    getattr(source.source, msg[1])(*msg[2], **msg[3])
                elif kind == "act":
                    _, req_id, verb, kwargs = msg
                    _start_action(port, req_id, verb, kwargs, send)
            snap = port.latest()
            status = (str(port.status), port.status_detail)
            events = port.drain_events()
            if (snap is not None and snap.tick != last_tick) or events or status != last_status:
                last_tick = snap.tick if snap is not None else -1
                last_status = status
                send(("snap", snap, events, source.last_pair if source is not None else None, *status))
            if port.closed:
                break
    finally:
        port.close(timeout_s=60.0)
        send(("closed", port.quit_result, str(port.status), port.status_detail, port.drain_events()))
        conn.close()


def _start_action(port: GcsPort, req_id: int, verb: str, kwargs: dict[str, Any], send: Any) -> None:
    loop = port._loop
    if loop is None or port.status != PortStatus.READY:
        send(("result", req_id, None, f"the loop is not ready ({port.status})"))
        return

    async def run() -> None:
        try:
            result = await port.act(verb, **kwargs)
        except Exception as exc:  # noqa: BLE001 - handed to the console
            send(("result", req_id, None, f"{type(exc).__name__}: {exc}"))
            return
        send(("result", req_id, result, ""))
    asyncio.run_coroutine_threadsafe(run(), loop)


class ProcessPort:
    """A LoopPort whose loop runs in a child process (see the module docstring)."""

    def __init__(self, config: GcsPortConfig) -> None:
        self.config = config
        self.environment = config.environment
        self.run_dir = config.run_dir
        kind = config.operator.get("kind", "none") if config.operator else "none"
        self.source: SourceTap | None = None if kind == "none" else SourceTap(_HandProxy(self), kind)
        self.status = PortStatus.STARTING
        self.status_detail = ""
        self.quit_result: GroupResult | None = None
        self._tuning, self._params = config.tuning, config.params
        self._latest: LoopSnapshot | None = None
        self._events: deque[Any] = deque(maxlen=5000)
        self._lock = threading.Lock()
        self._pending: dict[int, tuple[asyncio.AbstractEventLoop, asyncio.Future[GroupResult]]] = {}
        self._next_id = 0
        self._ready = threading.Event()
        self._done = threading.Event()
        self._conn: Connection | None = None
        self._proc: mp.process.BaseProcess | None = None
        self._reader: threading.Thread | None = None
        self._send_lock = threading.Lock()
        self.tick_times: list[tuple[int, float, float]] | None = None  # (tick, t_s, compute_s), for benchmarks

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        cfg = dataclasses.replace(self.config, source=None)
        self._proc = ctx.Process(target=_child_main, args=(child, cfg), name="swarmgcs-loop", daemon=False)
        self._proc.start()
        child.close()
        self._conn = parent
        self._reader = threading.Thread(target=self._read, name="swarmgcs-loop-reader", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self._conn is not None
        try:
            while True:
                try:
                    msg = self._conn.recv()
                except (EOFError, OSError):
                    break
                kind = msg[0]
                if kind == "snap":
                    _, snap, events, pair, status, detail = msg
                    if snap is not None:
                        self._latest = snap
                        if self.tick_times is not None:
                            self.tick_times.append((snap.tick, snap.t_s, snap.tick_compute_s))
                    if self.source is not None:
                        self.source.last_pair = pair
                    self.status, self.status_detail = PortStatus(status), detail
                    with self._lock:
                        self._events.extend(events)
                    if self.status in (PortStatus.READY, PortStatus.FAILED, PortStatus.CLOSED):
                        self._ready.set()
                elif kind == "result":
                    _, req_id, result, error = msg
                    entry = self._pending.pop(req_id, None)
                    if entry is not None:
                        loop, fut = entry
                        loop.call_soon_threadsafe(_settle, fut, result, error)
                elif kind == "closed":
                    _, self.quit_result, status, detail, events = msg
                    with self._lock:
                        self._events.extend(events)
                    self.status, self.status_detail = PortStatus(status), detail
                    break
        finally:
            if self.status not in (PortStatus.FAILED,):
                self.status = PortStatus.CLOSED
            for loop, fut in list(self._pending.values()):
                loop.call_soon_threadsafe(_settle, fut, None, "the loop process ended")
            self._pending.clear()
            self._ready.set()
            self._done.set()

    def _send(self, msg: tuple[Any, ...]) -> None:
        if self._conn is None:
            raise RuntimeError("the loop process is not running")
        with self._send_lock:
            try:
                self._conn.send(msg)
            except (OSError, BrokenPipeError) as exc:
                raise RuntimeError(f"the loop process is gone: {exc}") from None

    def close(self, timeout_s: float = 60.0) -> None:
        if self._proc is None:
            return
        if not self._done.is_set():
            with contextlib.suppress(RuntimeError):
                self._send(("close",))
            self._done.wait(timeout_s)
        self._proc.join(timeout_s)
        if self._proc.is_alive():  # did not stop in time: it must not outlive us
            self._proc.terminate()
            self._proc.join(10.0)
        if self._conn is not None:
            self._conn.close()

    async def aclose(self, timeout_s: float = 60.0) -> None:
        await asyncio.to_thread(self.close, timeout_s)

    @property
    def closed(self) -> bool:
        return self._done.is_set() and (self._proc is None or not self._proc.is_alive())

    async def wait_ready(self, timeout_s: float) -> None:
        if not await asyncio.to_thread(self._ready.wait, timeout_s):
            raise TimeoutError(f"loop not ready within {timeout_s} s: {self.status} {self.status_detail}")
        if self.status != PortStatus.READY:
            raise RuntimeError(f"loop not ready: {self.status} {self.status_detail}")

    # ------------------------------------------------------------------ LoopPort
    @property
    def tuning(self) -> Tuning:
        return self._tuning

    @property
    def params(self) -> CouzinParams:
        return self._params

    @property
    def pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    def latest(self) -> LoopSnapshot | None:
        return self._latest

    def drain_events(self) -> list[Any]:
        with self._lock:
            out = list(self._events)
            self._events.clear()
        return out

    def set_tuning(self, tuning: Tuning) -> None:
        self._tuning = tuning
        self._send(("tuning", tuning))

    def set_params(self, params: CouzinParams) -> None:
        self._params = params
        self._send(("params", params))

    async def act(self, verb: str, **kwargs: Any) -> GroupResult:
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[GroupResult] = loop.create_future()
        self._next_id += 1
        req_id = self._next_id
        self._pending[req_id] = (loop, fut)
        self._send(("act", req_id, verb, kwargs))
        return await fut


def _settle(fut: asyncio.Future[GroupResult], result: GroupResult | None, error: str) -> None:
    if fut.done():
        return
    if result is None:
        fut.set_exception(RuntimeError(error))
    else:
        fut.set_result(result)




