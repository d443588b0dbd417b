"""The ``ControllerSource`` port, the ``[operator]`` schema and the factory ``make_source``.

Every source answers ``sample(t_s, view)`` with the latest ``ControllerPair`` in world NED
(calibrated, weights already faded) without blocking, and releases its resources in
``close()``. Which source a scenario uses is its ``[operator]`` table: ``kind`` plus that kind's
own keys, listed in ``OPERATOR_KINDS`` (``operator_schema()`` gives the plain form the scenario
validator checks against; ``validate_operator`` fills defaults and raises
``OperatorConfigError`` with one line naming the key).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from gcs.types import ControllerPair, Environment, SwarmView

__all__ = [
    "ControllerSource",
    "KeySpec",
    "OPERATOR_KINDS",
    "OperatorConfigError",
    "OperatorKind",
    "SourceUnavailableError",
    "make_source",
    "operator_schema",
    "validate_operator",
]


@runtime_checkable
class ControllerSource(Protocol):
    """Where the two controller planes come from."""

    name: str

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        """The latest pair at loop time ``t_s`` in world NED; never blocks."""
        ...

    def close(self) -> None:
        """Release devices, threads and files. Idempotent."""
        ...


class OperatorConfigError(ValueError):
    """A bad ``[operator]`` table; the message is one line naming the key."""


class SourceUnavailableError(RuntimeError):
    """A source cannot start (SteamVR not running, no controllers, missing file).

    The message is one line that names the problem and the other sources; the CLI prints it
    and exits 2.
    """


OTHER_SOURCES_HINT = "use operator.kind = replay (with operator.file), keyboard, shepherd, canyon, pulse, hold or none instead"


@dataclass(frozen=True, slots=True)
class KeySpec:
    """One key of an operator kind. ``type`` is float, int, bool, str or list.

    Lists: ``item`` is the element type and ``length`` a fixed length (None: any). ``choices``
    restricts a str. A ``default`` of ``REQUIRED`` means the key must be given.
    """

    type: type
    default: Any
    description: str
    item: type | None = None
    length: int | None = None
    choices: tuple[str, ...] | None = None
    minimum: float | None = None
    maximum: float | None = None


REQUIRED: Any = object()


@dataclass(frozen=True, slots=True)
class OperatorKind:
    description: str
    factory: str  # "module:function" taking (config, environment=..., seed=...)
    keys: dict[str, KeySpec] = field(default_factory=dict)


def _vec3(default: list[float], description: str) -> KeySpec:
    return KeySpec(list, default, description, item=float, length=3)


_CALIBRATION_KEYS: dict[str, KeySpec] = {
    "scale": KeySpec(float, 10.0, "world metres per metre of hand travel", minimum=1e-6),
    "yaw_deg": KeySpec(float, 0.0, "world heading (deg, from north toward east) of the operator's forward"),
    "anchor": KeySpec(str, "centroid", "what the hands' rest point maps to: 'centroid' (smoothed swarm centroid) or 'fixed' (anchor_ned)",
                      choices=("centroid", "fixed")),
    "anchor_ned": _vec3([0.0, 0.0, 0.0], "world point (m) the rest point maps to when anchor = 'fixed'"),
    "anchor_smoothing_s": KeySpec(float, 0.5, "time constant of the centroid anchor's low-pass filter (s)", minimum=0.0),
}
_FADE_KEYS: dict[str, KeySpec] = {
    "fade_in_s": KeySpec(float, 0.25, "time for a hand's weight to go 0 -> 1 on engage/reacquire (s)", minimum=0.0),
    "fade_out_s": KeySpec(float, 0.5, "time for a hand's weight to go 1 -> 0 on release/tracking loss (s)", minimum=0.0),
}

# issue 18: a scripted operator engages only once the swarm has settled into its mill
_ENGAGE_KEYS: dict[str, KeySpec] = {
    "engage_m_group": KeySpec(float, 0.0, "engage only once the milling order seen has stayed at or above this for engage_hold_s (0: no wait)", minimum=0.0, maximum=1.0),
    "engage_hold_s": KeySpec(float, 10.0, "how long the milling order must hold before engaging (s)", minimum=0.0),
}

OPERATOR_KINDS: dict[str, OperatorKind] = {
    "none": OperatorKind("no operator: both hands idle", "vr_input.scripted:make_none"),
    "hold": OperatorKind(
        "a fixed plane held by one or both hands",
        "vr_input.scripted:make_hold",
        {
            "hands": KeySpec(str, "right", "which hand(s) hold the plane", choices=("left", "right", "both")),
            "pos_ned": _vec3([0.0, 0.0, 0.0], "a point of the plane (m); relative to the centroid if relative_to = 'centroid'"),
            "normal_ned": _vec3([1.0, 0.0, 0.0], "plane normal (any length, normalised)"),
            "vel_ned": _vec3([0.0, 0.0, 0.0], "plane velocity (m/s) reported to the damping term"),
            "relative_to": KeySpec(str, "world", "'world' or 'centroid' (the plane rides on the current centroid)",
                                   choices=("world", "centroid")),
            "start_s": KeySpec(float, 0.0, "engage at this time (s)"),
            "stop_s": KeySpec(float, math.inf, "disengage at this time (s)"),
        },
    ),
    "pulse": OperatorKind(
        "the paper's Fig. 4: pulses of influence along one axis",
        "vr_input.scripted:make_pulse",
        {
            "axis": KeySpec(str, "north", "pulse axis", choices=("north", "east", "down", "south", "west", "up")),
            "times_s": KeySpec(list, REQUIRED, "start time of each pulse (s)", item=float),
            "amplitudes_m": KeySpec(list, [5.0], "signed plane lead (m) per pulse; mean u = amplitude * K along +axis", item=float),
            "widths_s": KeySpec(list, [5.0], "duration of each pulse (s); one value applies to all", item=float),
            "ramp_s": KeySpec(float, 0.2, "linear fade in/out at each pulse edge (s), inside the width", minimum=0.0),
            "hand": KeySpec(str, "right", "which hand pulses", choices=("left", "right")),
            "follow": KeySpec(float, 0.0, "how much of the centroid's motion the plane follows during a pulse: 1 rides on the centroid (a constant push), 0 stays where the pulse put it (the push fades as the swarm arrives)", minimum=0.0, maximum=1.0),
        },
    ),
    "canyon": OperatorKind(
        "scripted human stand-in that guides the swarm through walls[wall_index]'s gap",
        "vr_input.scripted:make_canyon",
        {
            "wall_index": KeySpec(int, 0, "which Environment.walls entry to traverse", minimum=0),
            "start_s": KeySpec(float, 0.0, "when the operator engages (s)"),
            "latency_s": KeySpec(float, 0.3, "observation latency: the operator acts on the view this old (s)", minimum=0.0),
            "hand_speed_m_s": KeySpec(float, 1.0, "largest hand speed in tracking space (m/s)", minimum=1e-6),
            "hand_turn_deg_s": KeySpec(float, 180.0, "largest hand rotation rate (deg/s)", minimum=1e-6),
            "workspace_half_m": _vec3([0.6, 0.6, 0.4], "hand reach: half extents (forward, right, up) of the box around the rest point (m)"),
            "lead_m": KeySpec(float, 6.0, "how far (world m) ahead of the centroid the pushing plane is held", minimum=0.0),
            "release_margin_m": KeySpec(float, 3.0, "release both hands once every agent is this far past the wall (m)", minimum=0.0),
            "tremor_m": KeySpec(float, 0.0, "standard deviation of hand tremor (tracking m), drawn from the seed", minimum=0.0),
            "nudge_on_s": KeySpec(float, math.inf, "nudging: from start_s, hold the clutches this long (s), then let go for nudge_off_s, and again", minimum=1e-6),
            "nudge_off_s": KeySpec(float, 0.0, "nudging: let go this long (s) between nudges; 0: hold throughout (no nudging)", minimum=0.0),
            **_ENGAGE_KEYS,
            **_CALIBRATION_KEYS,
            **_FADE_KEYS,
        },
    ),
    "shepherd": OperatorKind(
        "scripted operator that watches the swarm and herds it through walls[wall_index]'s gap: collect when too wide for the lane, drive toward the goal at a regulated push (vr_input/shepherd.py)",
        "vr_input.shepherd:make_shepherd",
        {
            "wall_index": KeySpec(int, 0, "which Environment.walls entry to traverse", minimum=0),
            "start_s": KeySpec(float, 0.0, "do not engage before this time (s)"),
            "latency_s": KeySpec(float, 0.3, "observation latency: the operator acts on the view this old (s)", minimum=0.0),
            **_ENGAGE_KEYS,
            "push_target": KeySpec(float, 0.5, "the median |α·u_i| the driving plane is placed for (units of d_i)", minimum=0.0),
            "lead_max_m": KeySpec(float, 20.0, "farthest the driving plane is held ahead of the centroid (m)", minimum=0.0),
            "clear_m": KeySpec(float, 1.0, "the driving plane stays at least this far ahead of the swarm's front (m)", minimum=0.0),
            "plane_speed_m_s": KeySpec(float, 10.0, "largest speed of a plane in the world (m/s; a hand's 1 m/s at scale 10)", minimum=1e-6),
            "plane_turn_deg_s": KeySpec(float, 90.0, "largest turn rate of a plane's normal (deg/s)", minimum=1e-6),
            "standoff_m": KeySpec(float, 12.0, "the approach point lies this far before the wall's near face, on the lane's centre line (m)", minimum=0.0),
            "goal_beyond_m": KeySpec(float, 15.0, "the final goal lies this far past the far face, on the centre line (m)", minimum=0.0),
            "lane_margin_m": KeySpec(float, 1.0, "an agent closer than this to the lane's edge counts as outside the lane (m)", minimum=0.0),
            "collect_range_m": KeySpec(float, 30.0, "collect (narrow the swarm) only within this distance of the near face (m)", minimum=0.0),
            "face_guard_m": KeySpec(float, 10.0, "within this distance of the near face, no pull toward it while agents are outside the lane (m)", minimum=0.0),
            "drive_on_deg": KeySpec(float, 30.0, "start driving when the swarm's heading is this far off the goal (deg)", minimum=0.0, maximum=180.0),
            "drive_off_deg": KeySpec(float, 10.0, "let go once the heading is within this of the goal (and progress is twice min_progress_m_s) (deg)", minimum=0.0, maximum=180.0),
            "min_progress_m_s": KeySpec(float, 0.5, "drive while the swarm's speed toward the goal is below this (m/s)", minimum=0.0),
            "release_margin_m": KeySpec(float, 3.0, "let go of everything once every agent is this far past the far face (m)", minimum=0.0),
            **_FADE_KEYS,
        },
    ),
    "replay": OperatorKind(
        "a recorded session (JSONL, see docs/vr_input.md)",
        "vr_input.replay:make_replay",
        {
            "file": KeySpec(str, REQUIRED, "the .jsonl recording"),
            "clock": KeySpec(str, "sim", "'sim': recorded t_s against the loop's t_s; 'real': wall time at recorded speed",
                             choices=("sim", "real")),
            "speed": KeySpec(float, 1.0, "playback speed factor", minimum=1e-6),
            "offset_s": KeySpec(float, 0.0, "recording time = loop time - offset_s (sim clock)"),
            "loop": KeySpec(bool, False, "start again after the last sample"),
            "after_end": KeySpec(str, "hold", "past the end (no loop): 'hold' the last sample or go 'idle'",
                                 choices=("hold", "idle")),
        },
    ),
    "openvr": OperatorKind(
        "a real HTC Vive through SteamVR (pyopenvr)",
        "vr_input.openvr_source:make_openvr",
        {
            "app_type": KeySpec(str, "background", "OpenVR application type", choices=("background", "other")),
            "rate_hz": KeySpec(float, 120.0, "polling rate of the background thread (Hz, >= 90)", minimum=90.0),
            "clutch": KeySpec(str, "trigger", "button that engages a hand", choices=("trigger", "grip", "either", "always")),
            "calibration_file": KeySpec(str, "", "reference pose from 'swarmgcs vr calibrate' ('' : none)"),
            "connect_timeout_s": KeySpec(float, 2.0, "how long to wait for a controller at start (s)", minimum=0.0),
            "stale_s": KeySpec(float, 0.1, "a hand with no fresh poll for this long counts as lost (s)", minimum=0.0),
            "max_hand_speed_m_s": KeySpec(float, 8.0, "faster apparent motion is a jump and is rejected (m/s)", minimum=0.0),
            **_CALIBRATION_KEYS,
            **_FADE_KEYS,
        },
    ),
    "keyboard": OperatorKind(
        "two virtual controllers moved by method calls (the console binds keys)",
        "vr_input.keyboard:make_keyboard",
        {
            "step_m": KeySpec(float, 0.05, "hand travel per move step (tracking m)", minimum=0.0),
            "step_deg": KeySpec(float, 5.0, "hand rotation per rotate step (deg)", minimum=0.0),
            **_CALIBRATION_KEYS,
            **_FADE_KEYS,
        },
    ),
    "gamepad": OperatorKind(
        "two hands on a gamepad (W3C standard mapping): in the 3-D view's page (swarmgcs view; docs/web.md) or a local pad through evdev",
        "vr_input.gamepad:make_gamepad",
        {
            "input": KeySpec(str, "browser", "where the pad is read: 'browser' (the 3-D view's page, Gamepad API) or 'evdev' (a pad on this host; the [gamepad] extra)",
                             choices=("browser", "evdev")),
            "device": KeySpec(str, "", "input = 'evdev': the /dev/input/eventN to read ('': the first gamepad found)"),
            "hand_speed_m_s": KeySpec(float, 4.0, "plane speed at full stick deflection (world m/s, relative to the swarm)", minimum=0.0),
            "reach_m": KeySpec(float, 40.0, "farthest a plane goes from the swarm's (smoothed) centroid, horizontally (m)", minimum=0.0),
            "height_span_m": KeySpec(float, 10.0, "a fully pressed trigger holds its plane this far above the swarm (m)", minimum=0.0),
            "deadzone": KeySpec(float, 0.15, "radial stick dead zone (fraction of full deflection)", minimum=0.0, maximum=0.95),
            "clutch": KeySpec(str, "toggle", "shoulder buttons: 'toggle' (press to engage, press again to let go) or 'hold' (engaged while held)",
                              choices=("toggle", "hold")),
            "normal_cycle": KeySpec(str, "north,east,down", "the normals a stick press steps its plane through (comma-separated: north, east, down)"),
            "stale_s": KeySpec(float, 0.25, "no reading for this long: both hands count as lost and fade out (s)", minimum=0.0),
            "anchor": _CALIBRATION_KEYS["anchor"],
            "anchor_ned": _CALIBRATION_KEYS["anchor_ned"],
            "anchor_smoothing_s": _CALIBRATION_KEYS["anchor_smoothing_s"],
            **_FADE_KEYS,
        },
    ),
    "webxr": OperatorKind(
        "WebXR controllers in a browser, over the 3-D view's WebSocket (swarmgcs view; docs/web.md)",
        "vr_input.webxr:make_webxr",
        {
            "clutch": KeySpec(str, "trigger", "button that engages a hand", choices=("trigger", "grip", "either", "always")),
            "rest_tracking": _vec3([0.0, 1.1, -0.4], "where the hands rest in the XR local-floor space (m); maps to the anchor"),
            "stale_s": KeySpec(float, 0.25, "no message from the page for this long: both hands count as lost (s)", minimum=0.0),
            "max_hand_speed_m_s": KeySpec(float, 8.0, "faster apparent motion is a jump and is rejected (m/s)", minimum=0.0),
            **_CALIBRATION_KEYS,
            **_FADE_KEYS,
        },
    ),
}


def operator_schema() -> dict[str, dict[str, tuple[type, Any, str]]]:
    """``{kind: {key: (type, default, description)}}``; a default of ``None`` means required.

    ``kind`` itself is not listed among the keys. Lists are ``list`` (of floats).
    """
    return {
        kind: {key: (spec.type, None if spec.default is REQUIRED else spec.default, spec.description)
               for key, spec in k.keys.items()}
        for kind, k in OPERATOR_KINDS.items()
    }


def _check_value(kind: str, key: str, spec: KeySpec, value: Any) -> Any:
    where = f"operator.{key} (kind {kind!r})"

    def number(v: Any, what: type) -> float | int:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise OperatorConfigError(f"{where}: expected {what.__name__}, got {v!r}")
        if what is int and not isinstance(v, int):
            raise OperatorConfigError(f"{where}: expected int, got {v!r}")
        if isinstance(v, float) and math.isnan(v):
            raise OperatorConfigError(f"{where}: expected a number, got nan")
        if spec.minimum is not None and v < spec.minimum:
            raise OperatorConfigError(f"{where}: expected >= {spec.minimum}, got {v!r}")
        if spec.maximum is not None and v > spec.maximum:
            raise OperatorConfigError(f"{where}: expected <= {spec.maximum}, got {v!r}")
        return float(v) if what is float else int(v)

    if spec.type is bool:
        if not isinstance(value, bool):
            raise OperatorConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if spec.type in (int, float):
        return number(value, spec.type)
    if spec.type is str:
        if not isinstance(value, str):
            raise OperatorConfigError(f"{where}: expected a string, got {value!r}")
        if spec.choices is not None and value not in spec.choices:
            raise OperatorConfigError(f"{where}: expected one of {', '.join(spec.choices)}, got {value!r}")
        return value
    if spec.type is list:
        if not isinstance(value, (list, tuple)):
            raise OperatorConfigError(f"{where}: expected a list of numbers, got {value!r}")
        if spec.length is not None and len(value) != spec.length:
            raise OperatorConfigError(f"{where}: expected {spec.length} numbers, got {len(value)}")
        out = []
        for v in value:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise OperatorConfigError(f"{where}: expected finite numbers, got {v!r}")
            out.append(float(v))
        return out
    raise TypeError(f"unsupported KeySpec type {spec.type!r}")  # a bug in the table, not input


def validate_operator(config: Mapping[str, Any]) -> dict[str, Any]:
    """Check an ``[operator]`` table; return it with defaults filled (always has ``kind``)."""
    kind = config.get("kind", "none")
    if kind not in OPERATOR_KINDS:
        raise OperatorConfigError(f"operator.kind: expected one of {', '.join(OPERATOR_KINDS)}, got {kind!r}")
    spec = OPERATOR_KINDS[kind]
    unknown = sorted(set(config) - set(spec.keys) - {"kind"})
    if unknown:
        allowed = ", ".join(spec.keys) or "none"
        raise OperatorConfigError(f"operator.{unknown[0]}: unknown key for kind {kind!r} (allowed: {allowed})")
    out: dict[str, Any] = {"kind": kind}
    for key, ks in spec.keys.items():
        if key in config:
            out[key] = _check_value(kind, key, ks, config[key])
        elif ks.default is REQUIRED:
            raise OperatorConfigError(f"operator.{key}: required for kind {kind!r} ({ks.description})")
        else:
            out[key] = list(ks.default) if isinstance(ks.default, list) else ks.default
    return out


def make_source(config: Mapping[str, Any], *, environment: Environment, seed: int) -> ControllerSource:
    """Build the source an ``[operator]`` table asks for (validated first).

    Raises ``OperatorConfigError`` for bad keys/values and ``SourceUnavailableError`` when the
    device or file is not there.
    """
    cfg = validate_operator(config)
    module_name, func_name = OPERATOR_KINDS[cfg["kind"]].factory.split(":")
    factory = getattr(importlib.import_module(module_name), func_name)
    return factory(cfg, environment=environment, seed=seed)
