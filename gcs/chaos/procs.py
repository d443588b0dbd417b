"""Child processes the fault runner kills on purpose: vehicle workers and a GCS.

Vehicles run as ``python -m vehicles.worker JSON`` (the launcher's own worker), so one group of
instances can be SIGKILLed alone; the GCS child (``python -m gcs.chaos.gcs_child JSON``) flies the
fleet until it is SIGKILLed. Each start waits (bounded) for a readiness line on stdout.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import sys
from dataclasses import dataclass, field

__all__ = ["ChildProcess", "gcs_child", "vehicle_worker"]


@dataclass
class ChildProcess:
    argv: list[str]
    ready_prefix: bytes
    proc: asyncio.subprocess.Process | None = None
    ready_line: bytes = b""
    _extra: dict = field(default_factory=dict)

    async def start(self, timeout_s: float = 60.0) -> None:
        self.proc = await asyncio.create_subprocess_exec(
            *self.argv, stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.DEVNULL)
        assert self.proc.stdout is not None
        try:
            async with asyncio.timeout(timeout_s):
                while True:
                    line = await self.proc.stdout.readline()
                    if not line or line.startswith((self.ready_prefix, b"failed")):
                        break
        except TimeoutError:
            self.kill()
            raise RuntimeError(f"{' '.join(self.argv[:3])}: not ready within {timeout_s} s") from None
        self.ready_line = line
        if not line.startswith(self.ready_prefix):
            self.kill()
            raise RuntimeError(f"{' '.join(self.argv[:3])}: {line.decode(errors='replace').strip() or 'exited'}")

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.returncode is None

    def kill(self) -> None:
        """SIGKILL: no clean-up of any kind, as a crash or an OOM kill."""
        if self.alive:
            with contextlib.suppress(ProcessLookupError):
                self.proc.kill()  # type: ignore[union-attr]

    async def stop(self, grace_s: float = 8.0) -> None:
        if self.proc is None:
            return
        if self.proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.terminate()
            try:
                async with asyncio.timeout(grace_s):
                    await self.proc.wait()
            except TimeoutError:
                self.kill()
                await self.proc.wait()
        else:
            await self.proc.wait()


def vehicle_worker(count: int, instances: list[int], *, offset: int, speed_factor: float, model: str,
                   home: tuple[float, float, float], spacing_m: float, params: dict[str, float] | None = None,
                   signing_key_file: str | None = None, lockstep: tuple[str, int] | None = None) -> ChildProcess:
    config = {"count": count, "model": model, "instances": instances, "speed_factor": speed_factor,
              "home": list(home), "spacing_m": spacing_m, "unique_ports": False, "port_offset": offset,
              "signing_key_file": signing_key_file, "params": params or {},
              "lockstep": list(lockstep) if lockstep is not None else None}
    return ChildProcess([sys.executable, "-m", "vehicles.worker", json.dumps(config)], b"ready")


def gcs_child(config: dict) -> ChildProcess:
    return ChildProcess([sys.executable, "-m", "gcs.chaos.gcs_child", json.dumps(config)], b"flying")
