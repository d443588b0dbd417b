"""The console App: wires a ``LoopPort`` to the main screen. Screens own their handlers."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import threading
from pathlib import Path

from collections.abc import Mapping

from textual.app import App

from .keymap import bindings
from .oplog import OperatorLog
from .port_api import LoopPort
from .screens import ConsoleScreen
from .screens.main import ConsoleSettings

__all__ = ["ConsoleApp", "make_console"]

SIGNAL_EXIT_S = 40.0  # longer than the quit policy's bounded waits


class ConsoleApp(App[None]):
    CSS_PATH = "console.tcss"
    TITLE = "swarmgcs console"
    BINDINGS = bindings("app")

    def __init__(self, port: LoopPort, settings: ConsoleSettings | None = None,
                 oplog_path: Path | None = None, keymap: Mapping[str, str] | None = None) -> None:
        super().__init__()
        self.port = port
        self.settings = settings or ConsoleSettings()
        # binding id -> keys, checked by keymap_file.validate_keymap
        self.keymap = dict(keymap if keymap is not None else self.settings.keymap)
        if self.keymap:
            self.set_keymap(self.keymap)
        self.oplog = OperatorLog(oplog_path)
        self.quitting = False
        self._signalled = False

    def on_mount(self) -> None:
        self._quit_on_signals()
        self.push_screen(ConsoleScreen(self.port, self.settings, self.oplog))
        if self.settings.auto_quit_s is not None:
            self.set_timer(self.settings.auto_quit_s, self.action_quit)

    def _quit_on_signals(self) -> None:
        """SIGTERM/SIGHUP quit like ctrl+q: the quit policy is applied and the vehicles stopped.

        With the terminal gone (SIGHUP) Textual may never finish restoring it, so a watchdog
        ends the process ``SIGNAL_EXIT_S`` after the signal (the port closed first); a second
        signal ends it at once, the port closed first as well."""
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGHUP):
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                loop.add_signal_handler(sig, self._on_signal)

    def _on_signal(self) -> None:
        if self._signalled:
            self._hard_exit()
        self._signalled = True
        watchdog = threading.Timer(SIGNAL_EXIT_S, self._hard_exit)
        watchdog.daemon = True
        watchdog.start()
        self.call_later(self.action_quit)

    def _hard_exit(self) -> None:
        close = getattr(self.port, "close", None)
        if close is not None:
            with contextlib.suppress(Exception):
                close()
        self.oplog.close()
        os._exit(1)

    async def action_quit(self) -> None:
        if self.quitting:
            return
        self.quitting = True
        screen = self.screen
        if isinstance(screen, ConsoleScreen):
            screen.log_line(f"quitting: quit policy '{self.settings.on_quit}' for airborne vehicles, then stop")
        self.run_worker(self._close_then_exit(), group="quit", exit_on_error=False)

    async def _close_then_exit(self) -> None:
        try:
            await self.port.aclose()
            result = getattr(self.port, "quit_result", None)
            self.oplog.write("quit", t_s=None, tick=None, policy=self.settings.on_quit,
                             rows=[[r.sysid, r.ok, r.outcome, r.detail] for r in result.rows] if result else [])
        finally:
            self.oplog.close()
            if self._signalled:  # the terminal may be gone: do not wait on restoring it
                os._exit(0)
            self.exit()


def make_console(port: LoopPort, settings: ConsoleSettings | None = None, oplog_path: Path | None = None,
                 keymap: Mapping[str, str] | None = None) -> ConsoleApp:
    """The App around any ``LoopPort`` (the real ``GcsPort`` or a test fake); ``keymap`` remaps
    binding ids (``keymap_file.load_keymap``)."""
    return ConsoleApp(port, settings, oplog_path, keymap)
