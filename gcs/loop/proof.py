"""Proof, not only ACK: the state change each action must cause, as seen in the vehicle's own
telemetry (HEARTBEAT mode and armed flag, EXTENDED_SYS_STATE landed state). Pure predicates over
a link ``VehicleRecord``; ``gcs.loop.actions`` awaits them (bounded) after an ACCEPTED ACK, and an
ACCEPTED command whose state never changes is a failure."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gcs.link.enums import MavLandedState
from px4_contract import FlightMode, flight_mode_from_custom

__all__ = ["ARMED", "DISARMED", "LANDED", "PROOF_TIMEOUT_S", "Proof", "mode_is", "state_text"]

# link-clock seconds from the ACK to the state change: the link asks for HEARTBEAT at 4 Hz, so a
# mode or armed change shows within 0.25 s plus delivery; 3 s leaves room for a loaded box
PROOF_TIMEOUT_S = 3.0


def state_text(rec: Any) -> str:
    """``mode AUTO_LOITER, armed, in air``: what the vehicle says it is doing now."""
    mode = flight_mode_from_custom(int(rec.custom_mode))
    name = mode.name if mode is not None else f"custom {int(rec.custom_mode):#x}"
    try:
        landed = MavLandedState(int(rec.landed_state)).name.lower().replace("_", " ")
    except ValueError:
        landed = f"landed state {int(rec.landed_state)}"
    return f"mode {name}, {'armed' if rec.armed else 'disarmed'}, {landed}"


@dataclass(frozen=True, slots=True)
class Proof:
    what: str  # "mode AUTO_LAND", "armed"
    holds: Callable[[Any], bool]  # VehicleRecord -> the change is seen

    def describe_state(self, rec: Any) -> str:
        return state_text(rec)


def mode_is(mode: FlightMode) -> Proof:
    value = int(mode)
    return Proof(f"mode {mode.name}", lambda r: int(r.custom_mode) == value)


ARMED = Proof("armed", lambda r: bool(r.armed))
DISARMED = Proof("disarmed", lambda r: not r.armed)
LANDED = Proof("on the ground, disarmed",
               lambda r: not r.armed and int(r.landed_state) in (MavLandedState.ON_GROUND, MavLandedState.UNDEFINED))
