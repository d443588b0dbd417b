"""What the console's UI sees of the loop: the ``LoopPort`` protocol, its status, its events.

``GcsPort`` (port.py, the loop on a thread) and ``ProcessPort`` (proc_port.py, the loop in a
child process) implement it; the console's tests drive the UI with fakes of it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from gcs.loop import GroupResult, LoopSnapshot
from gcs.types import CouzinParams, Environment, Tuning

if TYPE_CHECKING:
    from .port_config import SourceTap

__all__ = ["ACTIONS", "ConsoleEvent", "LoopPort", "PortStatus"]


class PortStatus(enum.StrEnum):
    STARTING = "starting"
    WAITING = "waiting for vehicles"
    READY = "ready"
    FAILED = "failed"
    CLOSING = "closing"
    CLOSED = "closed"


@dataclass(frozen=True, slots=True)
class ConsoleEvent:
    """One line for the event log: a link or loop event, or something the console did."""

    t_s: float
    sysid: int  # 0: not about one vehicle
    kind: str
    detail: str = ""


class LoopPort(Protocol):
    """What the console needs from the loop. ``GcsPort`` is the real one; tests use fakes."""

    status: PortStatus
    status_detail: str
    environment: Environment
    source: SourceTap | None
    run_dir: Path | None

    @property
    def tuning(self) -> Tuning: ...
    @property
    def params(self) -> CouzinParams: ...
    def latest(self) -> LoopSnapshot | None: ...
    def drain_events(self) -> list[ConsoleEvent]: ...
    def set_tuning(self, tuning: Tuning) -> None: ...
    def set_params(self, params: CouzinParams) -> None: ...
    async def act(self, verb: str, **kwargs: Any) -> GroupResult: ...
    async def aclose(self, timeout_s: float = 30.0) -> None: ...


ACTIONS = ("arm_all", "takeoff_all", "start_swarm", "hold_all", "land_all", "rtl_all", "kill_all", "leave_swarm",
           "rejoin_swarm", "override_preflight",  # Gcs verbs; each but the last takes sysids=[...]
           "land_waves", "rtl_waves", "abort_waves", "set_param_all")  # waves take plan= and spacing=
