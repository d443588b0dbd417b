"""Start and stop simulated vehicles as child processes, through their public CLI.

``swarmgcs vehicles --count N ...`` prints one line ``ready: N vehicles`` once every vehicle
sends heartbeats; we wait for that line (bounded), and on the way out we SIGTERM its process
group and SIGKILL what is left after a grace period, so no process outlives the run.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Self

__all__ = ["VehicleLaunchError", "VehicleSpec", "VehiclesProcess"]

log = logging.getLogger(__name__)
_CLK_TCK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


class VehicleLaunchError(RuntimeError):
    """The vehicles could not be started; the message says why (their stderr tail included)."""


@dataclass(frozen=True, slots=True)
class VehicleSpec:
    count: int
    model: str = "point"
    speed_factor: float = 1.0
    home: tuple[float, float, float] | None = None  # lat, lon, alt AMSL of the grid centre
    spacing_m: float = 5.0
    port_offset: int = 0
    processes: int | None = None
    signing_key_file: Path | None = None
    params: tuple[tuple[str, float], ...] = ()
    lockstep: tuple[str, int] | None = None  # a LockstepClock's address: the vehicles step only as it grants

    def argv(self) -> list[str]:
        args = [sys.executable, "-m", "vehicles", "--count", str(self.count), "--model", self.model,
                "--speed-factor", repr(float(self.speed_factor)), "--spacing", repr(float(self.spacing_m)),
                "--port-offset", str(self.port_offset)]
        if self.home is not None:
            args += ["--home", ",".join(repr(float(x)) for x in self.home)]
        if self.processes is not None:
            args += ["--processes", str(self.processes)]
        if self.signing_key_file is not None:
            args += ["--signing-key", str(self.signing_key_file)]
        for name, value in self.params:
            args += ["--param", f"{name}={value}"]
        if self.lockstep is not None:
            args += ["--lockstep", f"{self.lockstep[0]}:{self.lockstep[1]}"]
        return args


class VehiclesProcess:
    """``async with VehiclesProcess(spec) as v`` starts the vehicles and waits until ready."""

    def __init__(self, spec: VehicleSpec, *, ready_timeout_s: float = 60.0, stderr_path: Path | None = None) -> None:
        self.spec = spec
        self.ready_timeout_s = ready_timeout_s
        self.stderr_path = stderr_path
        self.proc: asyncio.subprocess.Process | None = None
        self._stderr_file: object | None = None

    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    async def start(self) -> None:
        stderr: int | object = asyncio.subprocess.PIPE
        if self.stderr_path is not None:
            self.stderr_path.parent.mkdir(parents=True, exist_ok=True)
            self._stderr_file = open(self.stderr_path, "wb")  # noqa: SIM115, ASYNC230 - once, before the child starts
            stderr = self._stderr_file
        self.proc = await asyncio.create_subprocess_exec(
            *self.spec.argv(), stdin=asyncio.subprocess.DEVNULL, stdout=asyncio.subprocess.PIPE, stderr=stderr,
            start_new_session=True)
        assert self.proc.stdout is not None
        try:
            async with asyncio.timeout(self.ready_timeout_s):
                line = await self.proc.stdout.readline()
        except TimeoutError:
            await self.stop()
            raise VehicleLaunchError(f"vehicles not ready within {self.ready_timeout_s} s "
                                     f"({' '.join(self.spec.argv()[2:])}){self._stderr_tail()}") from None
        if not line.startswith(b"ready"):
            code = await self._finish()
            log.error("vehicles exited with status %s before ready", code)
            raise VehicleLaunchError(f"vehicles exited with status {code} before ready "
                                     f"({' '.join(self.spec.argv()[2:])}){self._stderr_tail()}")
        log.info("vehicles process %d: %s (%d %s, port offset %d)", self.proc.pid, line.decode().strip(),
                 self.spec.count, self.spec.model, self.spec.port_offset)

    def _stderr_tail(self) -> str:
        if self.stderr_path is not None and self.stderr_path.exists():
            text = self.stderr_path.read_text(encoding="utf-8", errors="replace").strip().splitlines()[-5:]
            return (": " + " | ".join(text)) if text else ""
        return ""

    async def _finish(self) -> int | None:
        if self.proc is None:
            return None
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(10.0):
                return await self.proc.wait()
        return self.proc.returncode

    def cpu_s(self) -> float:
        """CPU seconds (user + system) used so far by the launcher and every process under it
        (Linux /proc; 0.0 where that is not readable)."""
        if self.proc is None:
            return 0.0
        stats: dict[int, tuple[int, float]] = {}
        with contextlib.suppress(OSError):
            for entry in os.listdir("/proc"):
                if entry.isdigit():
                    try:
                        with open(f"/proc/{entry}/stat", encoding="ascii", errors="replace") as fh:
                            fields = fh.read().rsplit(")", 1)[1].split()
                    except OSError:
                        continue
                    stats[int(entry)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / _CLK_TCK)
        tree, total, todo = set(), 0.0, [self.proc.pid]
        while todo:
            pid = todo.pop()
            if pid in tree or pid not in stats:
                continue
            tree.add(pid)
            total += stats[pid][1]
            todo.extend(p for p, (ppid, _) in stats.items() if ppid == pid)
        return total

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.returncode is None

    async def stop(self, grace_s: float = 8.0) -> None:
        proc = self.proc
        if proc is not None and proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGTERM)
            try:
                async with asyncio.timeout(grace_s):
                    await proc.wait()
            except TimeoutError:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                await proc.wait()
        if proc is not None:
            log.info("vehicles process %d: stopped, status %s", proc.pid, proc.returncode)
        # the launcher's workers run in sessions of their own: SIGTERM makes the launcher stop them;
        # after a SIGKILL they see their stdin close and exit by themselves
        if self._stderr_file is not None:
            self._stderr_file.close()  # type: ignore[attr-defined]
            self._stderr_file = None
