"""Shared pieces of the loop integration tests: scenario-like settings and vehicle processes."""

from __future__ import annotations

import asyncio
import contextlib
import json
import sys

from gcs.frames import GeoPoint
from gcs.link import LinkConfig
from gcs.loop import GcsConfig
from gcs.types import CouzinParams, Environment, Tuning
from px4_contract import DEFAULT_HOME

REF = GeoPoint(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, DEFAULT_HOME.alt_amsl_m)
MILLING = CouzinParams(r_r=1.0, dr_o=1.0, dr_a=14.0, speed_m_s=3.0)
ENV = Environment(ground=True, ceiling_d_m=-80.0, min_separation_m=0.5)
TUNING = Tuning(0.0, 1.0, 0.5)


def gcs_config(offset: int, speed_factor: float, **link_kw: object) -> GcsConfig:
    link = LinkConfig(host="127.0.0.1", port_offset=offset, **link_kw)  # type: ignore[arg-type]
    return GcsConfig(link=link, reference=REF, speed_factor=speed_factor)


class Worker:
    """One ``vehicles.worker`` process hosting some instances (so a test can kill just it)."""

    def __init__(self, count: int, instances: list[int], *, offset: int, speed_factor: float,
                 model: str = "point", spacing_m: float = 5.0, lockstep: tuple[str, int] | None = None) -> None:
        """``lockstep``: a started LockstepClock's address, to step on the GCS's clock."""
        self.config = {"count": count, "model": model, "instances": instances, "speed_factor": speed_factor,
                       "home": [REF.lat_deg, REF.lon_deg, REF.alt_m], "spacing_m": spacing_m,
                       "unique_ports": False, "port_offset": offset, "signing_key_file": None, "params": {},
                       "lockstep": list(lockstep) if lockstep is not None else None}
        self.proc: asyncio.subprocess.Process | None = None

    async def start(self, timeout_s: float = 120.0) -> None:  # "it comes up at all": wide for a loaded box
        self.proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "vehicles.worker", json.dumps(self.config),
            stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.DEVNULL)
        assert self.proc.stdout is not None
        async with asyncio.timeout(timeout_s):
            line = await self.proc.stdout.readline()
        assert line.startswith(b"ready"), line

    def kill(self) -> None:
        if self.proc is not None and self.proc.returncode is None:
            self.proc.kill()

    async def stop(self) -> None:
        if self.proc is None:
            return
        if self.proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                self.proc.terminate()
            try:
                async with asyncio.timeout(10.0):
                    await self.proc.wait()
            except TimeoutError:
                self.proc.kill()
                await self.proc.wait()
