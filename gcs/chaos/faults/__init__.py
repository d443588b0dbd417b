"""The fault table: each fault's name and the coroutine that flies it (``run(outcome, rig, offset)``).
One module per kind: wire, process, operator, telemetry."""

from __future__ import annotations

from collections.abc import Awaitable, Callable

from gcs.chaos.faults.operator import vr_dropout
from gcs.chaos.faults.process import gcs_kill, vehicle_kill
from gcs.chaos.faults.telemetry import bad_telemetry
from gcs.chaos.faults.wire import delay_jitter, dup_reorder, loss
from gcs.chaos.rig import FaultOutcome, Rig

__all__ = ["FAULTS"]

FAULTS: dict[str, Callable[[FaultOutcome, Rig, int], Awaitable[None]]] = {
    "loss_0": loss(0.0), "loss_10": loss(0.1), "loss_20": loss(0.2), "loss_30": loss(0.3),
    "delay_jitter": delay_jitter, "dup_reorder": dup_reorder,
    "vehicle_kill": vehicle_kill, "gcs_kill": gcs_kill,
    "vr_dropout": vr_dropout, "bad_telemetry": bad_telemetry,
}
