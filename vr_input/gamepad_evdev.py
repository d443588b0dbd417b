"""A gamepad on the console's own host, read through Linux evdev (the ``[gamepad]`` extra).

``EvdevReader(source, device)`` opens ``/dev/input/eventN`` (``device``; "" = the first device
that has a left stick and a south button) with python-evdev, and a daemon thread turns its events
into the W3C standard mapping's ``PadState`` (the kernel's gamepad layout, Documentation/input/
gamepad.rst: BTN_SOUTH/EAST/WEST/NORTH, BTN_TL/TR, ABS_Z/ABS_RZ or BTN_TL2/TR2 for the triggers,
ABS_X/Y and ABS_RX/RY for the sticks, BTN_THUMBL/R), which it pushes into the ``GamepadSource``
at least every ``PUSH_EVERY_S`` (a pad at rest sends no events, and the source would count a
silent input as lost). A read error (the pad unplugged) releases the hands: they fade out.

``map_event`` is the pure part (a state and one event in, the new state out); the tests drive
the thread with a fake device at the ``InputDevice`` boundary (``read_one``, ``absinfo``,
``capabilities``, ``fd``, ``close``).
"""

from __future__ import annotations

import select
import threading
from collections.abc import Callable
from typing import Any

from gcs.types import ControllerPair, SwarmView

from .base import SourceUnavailableError
from .gamepad import N_AXES, N_BUTTONS, GamepadSource, PadState, pad_state

__all__ = ["EvdevReader", "import_evdev", "map_event", "standard_codes"]

PUSH_EVERY_S = 0.05
EV_KEY, EV_ABS = 1, 3  # linux/input-event-codes.h


def import_evdev() -> Any:
    try:
        import evdev  # noqa: PLC0415 - an optional stack, imported where it is needed
    except ModuleNotFoundError:
        raise SourceUnavailableError("gamepad: input = 'evdev' needs the [gamepad] extra: "
                                     "pip install 'swarmgcs[gamepad]' (or use the browser pad: swarmgcs view "
                                     "--operator gamepad)") from None
    return evdev


def standard_codes(ecodes: Any) -> tuple[dict[int, int], dict[int, int], dict[int, int]]:
    """(key code -> standard button, abs code -> standard axis, abs code -> standard button
    for analogue triggers) from python-evdev's ``ecodes``."""
    buttons = {ecodes.BTN_SOUTH: 0, ecodes.BTN_EAST: 1, ecodes.BTN_WEST: 2, ecodes.BTN_NORTH: 3, ecodes.BTN_TL: 4,
               ecodes.BTN_TR: 5, ecodes.BTN_TL2: 6, ecodes.BTN_TR2: 7, ecodes.BTN_SELECT: 8, ecodes.BTN_START: 9,
               ecodes.BTN_THUMBL: 10, ecodes.BTN_THUMBR: 11, ecodes.BTN_MODE: 16}
    axes = {ecodes.ABS_X: 0, ecodes.ABS_Y: 1, ecodes.ABS_RX: 2, ecodes.ABS_RY: 3}
    triggers = {ecodes.ABS_Z: 6, ecodes.ABS_RZ: 7}
    return buttons, axes, triggers


def map_event(state: PadState, ev_type: int, code: int, value: int, codes: tuple[dict[int, int], dict[int, int],
              dict[int, int]], absrange: Callable[[int], tuple[int, int]]) -> PadState:
    """``state`` after one evdev event. Sticks map onto [-1, 1] over the axis's range (y down
    is +, as the standard mapping has it), triggers onto [0, 1]; other events change nothing."""
    buttons, axes, triggers = codes
    a, b = list(state.axes), list(state.buttons)
    if ev_type == EV_KEY and code in buttons:
        b[buttons[code]] = 1.0 if value else 0.0
    elif ev_type == EV_ABS and (code in axes or code in triggers):
        lo, hi = absrange(code)
        span = float(hi - lo) or 1.0
        if code in axes:
            a[axes[code]] = max(-1.0, min(1.0, 2.0 * (value - lo) / span - 1.0))
        else:
            b[triggers[code]] = max(0.0, min(1.0, (value - lo) / span))
    else:
        return state
    return PadState(tuple(a[:N_AXES]), tuple(b[:N_BUTTONS]), state.pad_id)


def _find_pad(evdev: Any) -> str:
    for path in evdev.list_devices():
        try:
            dev = evdev.InputDevice(path)
        except OSError:
            continue
        caps = dev.capabilities()
        keys, abses = caps.get(EV_KEY, []), [c[0] if isinstance(c, tuple) else c for c in caps.get(EV_ABS, [])]
        dev.close()
        if evdev.ecodes.BTN_SOUTH in keys and evdev.ecodes.ABS_X in abses:
            return str(path)
    raise SourceUnavailableError("gamepad: no gamepad among /dev/input/event* (none with a left stick and a "
                                 "south button, or no permission to read them: the 'input' group)")


class EvdevReader:
    """A ``ControllerSource``: the ``GamepadSource`` fed by a local pad on a daemon thread."""

    name = "gamepad"
    local_input = True  # the 3-D view's server must not feed the browser's pad into this one

    def __init__(self, source: GamepadSource, device: str = "", *, evdev_module: Any = None) -> None:
        evdev = evdev_module if evdev_module is not None else import_evdev()
        path = device or _find_pad(evdev)
        try:
            self.device = evdev.InputDevice(path)
        except OSError as exc:
            raise SourceUnavailableError(f"gamepad: cannot open {path}: {exc.strerror or exc}") from None
        self.source = source
        self.codes = standard_codes(evdev.ecodes)
        self._ranges: dict[int, tuple[int, int]] = {}
        self.state = pad_state(pad_id=str(getattr(self.device, "name", path)))
        self.events = 0
        self.error: str | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="swarmgcs-gamepad", daemon=True)
        self._thread.start()

    def _range(self, code: int) -> tuple[int, int]:
        if code not in self._ranges:
            info = self.device.absinfo(code)
            self._ranges[code] = (int(info.min), int(info.max))
        return self._ranges[code]

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                ready, _, _ = select.select([self.device.fd], [], [], PUSH_EVERY_S)
                if ready:
                    while (ev := self.device.read_one()) is not None:
                        self.state = map_event(self.state, ev.type, ev.code, ev.value, self.codes, self._range)
                        self.events += 1
                self.source.push(self.state, owner=self)
        except OSError as exc:  # unplugged: the hands fade out from where they were
            self.error = f"{exc.strerror or exc}"
            self.source.release(owner=self)

    # the ControllerSource port, and what the console shows
    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        return self.source.sample(t_s, view)

    @property
    def last_pair(self) -> ControllerPair | None:
        return self.source.last_pair

    def hand_state(self, hand: str) -> dict[str, Any]:
        return self.source.hand_state(hand)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        try:
            self.device.close()
        except OSError:
            pass
