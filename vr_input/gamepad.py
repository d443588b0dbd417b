"""Two hands on a gamepad: the ``gamepad`` operator kind (docs/vr_input.md, "Gamepad").

No headset needed. The pad is read in the 3-D view's page through the browser Gamepad API
(``navigator.getGamepads()``, the W3C "standard" mapping) and streamed over the view's WebSocket
(docs/web.md), or on the console's host from a Linux input device (``vr_input.gamepad_evdev``).
Either way one ``PadState`` at a time reaches ``GamepadSource.push``; the loop's ``sample()``
takes the latest one and never blocks.

Standard mapping (W3C Gamepad, "Remapping"): axes 0/1 the left stick (x right, y *down*), axes
2/3 the right stick; buttons 0-3 the face buttons (bottom, right, left, top), 4/5 the left/right
shoulder, 6/7 the left/right trigger (analogue 0..1), 10/11 the stick presses. Here:

* the left stick moves the left hand's plane, the right stick the right one, in the horizontal
  plane relative to the swarm: stick right = east, stick up = north; the deflection (outside a
  dead zone, rescaled to 0..1) sets the hand's speed up to ``hand_speed_m_s``; a released stick
  holds the plane where it is relative to the swarm;
* each trigger sets its hand's height: released, the plane's point is at the swarm's height;
  fully pressed, ``height_span_m`` above it;
* a shoulder button engages its hand (``clutch = "toggle"``: press to engage, press again to
  let go; ``"hold"``: engaged while held), with the usual fade (``vr_input.fading``);
* a stick press turns its plane's normal to the next of ``normal_cycle`` (north, east, down by
  default: a plane across the path, along it, level). The law is even in the normal, so a sign
  flip would change nothing; turning it is what changes which way the plane acts;
* the bottom face button (A) brings both planes back onto the swarm (offsets zero).

The hands go through the same chain as every hand-driven source: a tracking-space pose
(``RawSample``), the ``CentroidAnchor`` (the plane rides on the smoothed centroid) and the shared
``HandFader``. When pushes stop for ``stale_s`` (page closed, pad unplugged) both hands count as
lost: they fade to zero from where they were, exactly as WebXR's do, and their clutches are let
go (a pad that comes back starts disengaged).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.types import ControllerPair, Environment, SwarmView

from .calibration import AXES_TRACKING_TO_NED, Calibration, CentroidAnchor, PoseFilter, RawSample
from .fading import FadeSettings, HandFader

__all__ = ["BUTTON", "HANDS", "NORMALS", "GamepadMessageError", "GamepadSource", "PadState", "make_gamepad",
           "pad_state", "parse_gamepad_message"]

HANDS = ("left", "right")
N_AXES, N_BUTTONS = 4, 17  # the standard mapping's sticks and buttons (16 is the home button)
# standard-mapping button indices used here
BUTTON = {"recentre": 0, "shoulder_left": 4, "shoulder_right": 5, "trigger_left": 6, "trigger_right": 7,
          "stick_left": 10, "stick_right": 11}
PRESS_THRESHOLD = 0.5
NORMALS: dict[str, tuple[float, float, float]] = {"north": (1.0, 0.0, 0.0), "east": (0.0, 1.0, 0.0),
                                                  "down": (0.0, 0.0, 1.0)}
START_NORMAL = {"left": "east", "right": "north"}  # as the keyboard hands: left across east, right across north
CLUTCHES = ("toggle", "hold")


class GamepadMessageError(ValueError):
    """A malformed ``gamepad`` message; the text names the field."""


@dataclass(frozen=True, slots=True)
class PadState:
    """One reading of a standard-mapping pad: 4 axes in [-1, 1], 17 button values in [0, 1]."""

    axes: tuple[float, ...]
    buttons: tuple[float, ...]
    pad_id: str = ""

    def pressed(self, name: str) -> bool:
        return self.buttons[BUTTON[name]] >= PRESS_THRESHOLD


def pad_state(axes: Sequence[float] = (), buttons: Sequence[float] = (), pad_id: str = "") -> PadState:
    """A ``PadState`` padded with zeros to the standard lengths (extra entries are dropped)."""
    a = tuple(float(v) for v in list(axes)[:N_AXES]) + (0.0,) * max(0, N_AXES - len(axes))
    b = tuple(float(v) for v in list(buttons)[:N_BUTTONS]) + (0.0,) * max(0, N_BUTTONS - len(buttons))
    return PadState(a, b, pad_id)


def _numbers(msg: Mapping[str, Any], key: str, lo: float, hi: float, min_len: int, max_len: int) -> list[float]:
    value = msg.get(key)
    if not isinstance(value, list) or not min_len <= len(value) <= max_len:
        raise GamepadMessageError(f"gamepad.{key}: expected a list of {min_len} to {max_len} numbers")
    out = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
            raise GamepadMessageError(f"gamepad.{key}: expected numbers in [{lo:g}, {hi:g}], got {v!r}")
        out.append(float(v))
    return out


def parse_gamepad_message(msg: Mapping[str, Any]) -> PadState:
    """A ``gamepad`` message (already JSON-decoded) as a ``PadState``; see docs/web.md."""
    if msg.get("mapping") != "standard":
        raise GamepadMessageError(f"gamepad.mapping: expected 'standard' (the W3C standard layout), "
                                  f"got {msg.get('mapping')!r}")
    pad_id = msg.get("id", "")
    if not isinstance(pad_id, str) or len(pad_id) > 200:
        raise GamepadMessageError("gamepad.id: expected a string of at most 200 characters")
    t = msg.get("t_ms")
    if t is not None and (isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t)):
        raise GamepadMessageError("gamepad.t_ms: expected a finite number")
    axes = _numbers(msg, "axes", -1.0, 1.0, N_AXES, 16)
    buttons = _numbers(msg, "buttons", 0.0, 1.0, 12, 32)
    return pad_state(axes, buttons, pad_id)


def _rotation_with_z(z: np.ndarray) -> np.ndarray:
    """A rotation (tracking space) whose local Z axis is the unit vector ``z``."""
    helper = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _deadzone(x: float, y: float, zone: float) -> tuple[float, float]:
    """Radial dead zone: inside ``zone`` nothing, beyond it rescaled so full deflection is 1."""
    r = math.hypot(x, y)
    if r <= zone:
        return 0.0, 0.0
    k = min(1.0, (r - zone) / (1.0 - zone)) / r
    return x * k, y * k


class GamepadSource:
    """The ``gamepad`` operator kind: a ``ControllerSource`` fed by ``push(PadState)``."""

    name = "gamepad"

    def __init__(self, *, anchor: CentroidAnchor | None = None, fade: FadeSettings | None = None,
                 hand_speed_m_s: float = 4.0, reach_m: float = 40.0, height_span_m: float = 10.0,
                 deadzone: float = 0.15, clutch: str = "toggle", normal_cycle: Sequence[str] = ("north", "east", "down"),
                 stale_s: float = 0.25, monotonic: Callable[[], float] = time.monotonic) -> None:
        if clutch not in CLUTCHES:
            raise ValueError(f"clutch must be one of {', '.join(CLUTCHES)}, got {clutch!r}")
        bad = [n for n in normal_cycle if n not in NORMALS]
        if not normal_cycle or bad:
            raise ValueError(f"normal_cycle: expected names among {', '.join(NORMALS)}, got {list(normal_cycle)!r}")
        if not 0.0 <= deadzone < 1.0:
            raise ValueError(f"deadzone must be in [0, 1), got {deadzone!r}")
        self.calibration = Calibration(scale=1.0)  # tracking metres are world metres; forward = north
        self.anchor = anchor or CentroidAnchor("centroid")
        self.hand_speed_m_s, self.reach_m, self.height_span_m = hand_speed_m_s, reach_m, height_span_m
        self.deadzone, self.clutch, self.stale_s = deadzone, clutch, stale_s
        self.normal_cycle = tuple(normal_cycle)
        self._monotonic = monotonic
        self._faders = {h: HandFader(fade) for h in HANDS}
        self._filters = {h: PoseFilter(max_speed_m_s=math.inf, vel_smoothing_s=0.2) for h in HANDS}
        self._lock = threading.Lock()
        self._pad: PadState | None = None
        self._pad_wall_s = -math.inf
        self._owner: object | None = None
        self._offset_ne = {h: np.zeros(2) for h in HANDS}  # world metres from the anchor (north, east)
        self._normal = {h: START_NORMAL[h] if START_NORMAL[h] in self.normal_cycle else self.normal_cycle[0]
                        for h in HANDS}
        self._toggled = {h: False for h in HANDS}
        self._t_prev: float | None = None
        self.pushes = 0
        self.refused_busy = 0
        self.last_pair: ControllerPair | None = None
        self.last_anchor_ned = np.zeros(3)

    # -- input side (the web server's handler, or the evdev thread) --------------------------------
    def push(self, pad: PadState, owner: object = None) -> bool:
        """Take one reading (False: another page owns the pad input right now). Button presses
        (rising edges since the previous reading) toggle clutches, turn normals, recentre."""
        now = self._monotonic()
        with self._lock:
            live = now - self._pad_wall_s <= self.stale_s
            if owner is not self._owner and self._owner is not None and live:
                self.refused_busy += 1
                return False
            prev = self._pad if live and owner is self._owner else None
            self._owner = owner
            for hand in HANDS:
                if self._edge(prev, pad, f"shoulder_{hand}") and self.clutch == "toggle":
                    self._toggled[hand] = not self._toggled[hand]
                if self._edge(prev, pad, f"stick_{hand}"):
                    k = self.normal_cycle.index(self._normal[hand]) if self._normal[hand] in self.normal_cycle else -1
                    self._normal[hand] = self.normal_cycle[(k + 1) % len(self.normal_cycle)]
            if self._edge(prev, pad, "recentre"):
                for hand in HANDS:
                    self._offset_ne[hand] = np.zeros(2)
            self._pad, self._pad_wall_s = pad, now
            self.pushes += 1
        return True

    @staticmethod
    def _edge(prev: PadState | None, pad: PadState, name: str) -> bool:
        return pad.pressed(name) and not (prev is not None and prev.pressed(name))

    def release(self, owner: object = None) -> None:
        """The page (or device) that owned the pad went away: both hands are lost from now on."""
        with self._lock:
            if owner is not self._owner:
                return
            self._pad, self._pad_wall_s, self._owner = None, -math.inf, None
            self._toggled = {h: False for h in HANDS}

    @property
    def live(self) -> bool:
        """A reading arrived within ``stale_s``."""
        with self._lock:
            return self._monotonic() - self._pad_wall_s <= self.stale_s

    def hand_state(self, hand: str) -> dict[str, Any]:
        """For display: the plane's offset from the swarm (north, east m), its normal's name, clutch."""
        with self._lock:
            return {"offset_ne_m": self._offset_ne[hand].tolist(), "normal": self._normal[hand],
                    "clutch": self._clutch(hand, self._pad)}

    def _clutch(self, hand: str, pad: PadState | None) -> bool:
        if pad is None:
            return False
        return self._toggled[hand] if self.clutch == "toggle" else pad.pressed(f"shoulder_{hand}")

    # -- loop side ----------------------------------------------------------------------------------
    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        anchor_ned, anchor_vel = self.anchor.update(t_s, view.centroid_ned if len(view.pos_ned) else None)
        dt = 0.0 if self._t_prev is None else max(t_s - self._t_prev, 0.0)
        self._t_prev = t_s
        with self._lock:
            live = self._monotonic() - self._pad_wall_s <= self.stale_s
            if not live and self._pad is not None:  # the page stopped sending: let go, hold the planes
                self._pad, self._toggled = None, {h: False for h in HANDS}
            pad = self._pad
            state = {}
            for i, hand in enumerate(HANDS):
                if pad is not None:
                    east, down = _deadzone(pad.axes[2 * i], pad.axes[2 * i + 1], self.deadzone)
                    step = np.array([-down, east]) * self.hand_speed_m_s * dt  # stick up (y < 0) = north
                    off = self._offset_ne[hand] + step
                    r = float(np.hypot(*off))
                    self._offset_ne[hand] = off if r <= self.reach_m else off * (self.reach_m / r)
                height = self.height_span_m * (pad.buttons[BUTTON[f"trigger_{hand}"]] if pad is not None else 0.0)
                state[hand] = (self._offset_ne[hand].copy(), height, self._normal[hand], self._clutch(hand, pad))
        poses = []
        for hand in HANDS:
            raw = None
            (north, east), up, normal, clutch = state[hand]
            # tracking space (+X right = east, +Y up, -Z forward = north), 1 m = 1 m of world
            pos = np.array([east, up, -north])
            rot = _rotation_with_z(AXES_TRACKING_TO_NED.T @ np.array(NORMALS[normal]))
            f = self._filters[hand]
            if pad is not None:
                f.accept(t_s, pos, rot, None)
                raw = RawSample(pos, rot, f.vel.copy(), True, clutch, t_s)
            poses.append(self._faders[hand].pose(t_s, raw, self.calibration, anchor_ned, anchor_vel))
        pair = ControllerPair(*poses)
        self.last_pair, self.last_anchor_ned = pair, anchor_ned
        return pair

    def close(self) -> None:
        pass


def make_gamepad(cfg: Mapping[str, Any], *, environment: Environment, seed: int) -> Any:
    """The browser pad (``input = "browser"``: fed by the 3-D view's server) or a local one
    (``input = "evdev"``: a reader thread on ``device``, ``vr_input.gamepad_evdev``)."""
    from .base import OperatorConfigError

    cycle = tuple(n.strip() for n in cfg["normal_cycle"].split(",") if n.strip())
    if not cycle or any(n not in NORMALS for n in cycle):
        raise OperatorConfigError(f"operator.normal_cycle (kind 'gamepad'): expected names among "
                                  f"{', '.join(NORMALS)} separated by commas, got {cfg['normal_cycle']!r}")
    source = GamepadSource(anchor=CentroidAnchor(cfg["anchor"], np.array(cfg["anchor_ned"]), cfg["anchor_smoothing_s"]),
                           fade=FadeSettings(cfg["fade_in_s"], cfg["fade_out_s"]), hand_speed_m_s=cfg["hand_speed_m_s"],
                           reach_m=cfg["reach_m"], height_span_m=cfg["height_span_m"], deadzone=cfg["deadzone"],
                           clutch=cfg["clutch"], normal_cycle=cycle, stale_s=cfg["stale_s"])
    if cfg["input"] == "evdev":
        from .gamepad_evdev import EvdevReader

        return EvdevReader(source, cfg["device"])
    return source
