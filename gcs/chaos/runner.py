"""The fault runner: fly one fault of the table (gcs/chaos/faults) on a port block of its own and
return its outcome; errors are recorded in the outcome, not raised. The rig, the recorder and
each kind of fault have their own modules (gcs/chaos/rig.py, recorder.py, faults/)."""

from __future__ import annotations

import asyncio
import logging
import time

from gcs.chaos.faults import FAULTS
from gcs.chaos.rig import FaultOutcome, Rig
from px4_contract.port_blocks import acquire_port_block

__all__ = ["FAULTS", "FaultOutcome", "Rig", "run_fault"]

log = logging.getLogger(__name__)


async def run_fault(name: str, rig: Rig = Rig()) -> FaultOutcome:
    """Fly ``rig`` through fault ``name`` and return the outcome (errors are recorded, not raised)."""
    o = FaultOutcome(name, rig.model, rig.n, rig.speed_factor)
    log.info("fault %s: %d %s vehicles, speed factor %g", name, rig.n, rig.model, rig.speed_factor)
    t0 = time.monotonic()
    for attempt in range(3):
        # a port block no other process on this machine holds (px4_contract.port_blocks); a bind
        # error can still come from someone who binds without the locks: the next block then
        block = None if rig.offset is not None else await asyncio.to_thread(acquire_port_block)
        offset = rig.offset + attempt * 100 if block is None else block.offset  # type: ignore[operator]
        try:
            await FAULTS[name](o, rig, offset)
            o.error = ""
            break
        except (OSError, RuntimeError, TimeoutError) as exc:
            o.error = f"{type(exc).__name__}: {exc}"
            if "bind" not in str(exc) and "in use" not in str(exc) and "exited" not in str(exc):
                break
        finally:
            if block is not None:
                block.release()
    o.wall_s = time.monotonic() - t0
    o.error = o.error[:300]
    if o.error:
        log.warning("fault %s: %s", name, o.error)
    log.info("fault %s: done in %.1f s wall", name, o.wall_s)
    return o
