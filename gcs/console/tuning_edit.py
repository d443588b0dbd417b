"""Live tuning as pure data: the editable fields, their steps and limits, presets and undo.

A change is a new ``Settings`` (a ``Tuning`` plus ``CouzinParams``), validated by those types
and by the console's own ranges; an invalid value raises ``InvalidValue`` with a one-line message
and changes nothing.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections import deque
from dataclasses import dataclass
from typing import Literal

import numpy as np

from gcs.types import CouzinParams, Tuning

__all__ = ["FIELDS", "PRESETS", "Change", "FieldSpec", "InvalidValue", "Settings", "TuningEditor",
           "field_value", "influence_fields", "parse_value", "with_value"]


class InvalidValue(ValueError):
    """A refused value; the message is meant for the operator."""


@dataclass(frozen=True, slots=True, eq=False)
class Settings:
    tuning: Tuning
    params: CouzinParams


@dataclass(frozen=True, slots=True)
class FieldSpec:
    key: str
    label: str
    target: Literal["tuning", "params"]
    fine: float
    coarse: float
    minimum: float
    maximum: float
    unit: str = ""
    optional: bool = False  # 0 means "not set" (None): e.g. u_max = 0 is no limit
    choices: tuple[str, ...] = ()  # a choice field (an enum): steps cycle through these

    def text(self, value: float) -> str:
        """How the panel shows a value of this field."""
        if self.choices:
            return self.choices[int(value)]
        if self.optional and value == 0.0:
            return "off"
        return f"{value:.3g}"


# the influence keys the console knows how to step; any other field of ``Tuning`` (a key the
# science adds) is editable too, with GENERIC steps and limits and a unit read from its name
_KNOWN: dict[str, tuple[str, float, float, float, float, str]] = {
    "alpha": ("α", 0.1, 1.0, 0.0, 100.0, ""),
    "K": ("K", 0.05, 0.5, 0.0, 100.0, "1/m"),
    "B": ("B", 0.05, 0.5, 0.0, 100.0, "s/m"),
    "u_max": ("u_max", 0.05, 0.5, 0.0, 100.0, ""),
}
GENERIC = (0.1, 1.0, 0.0, 1000.0)
_UNITS = (("_m_s", "m/s"), ("_m", "m"), ("_s", "s"), ("_deg", "deg"))
_AXIS = {"n": 0, "e": 1, "d": 2}


def _unit_of(name: str) -> str:
    return next((u for suffix, u in _UNITS if name.endswith(suffix)), "")


SWITCH = ("off", "on")  # the choices of a bool influence key


def influence_fields() -> tuple[FieldSpec, ...]:
    """One field per influence key, read off ``Tuning`` itself: a float (or a float that may be
    None, shown as "off" at 0), a 3x3 matrix (its three diagonal entries), an enum (a choice) or
    a bool (a switch, off/on).
    A key added to ``Tuning`` appears here without a change to the console."""
    sample = Tuning(alpha=0.0)
    out: list[FieldSpec] = []
    for f in dataclasses.fields(Tuning):
        value = getattr(sample, f.name)
        label, fine, coarse, lo, hi, unit = _KNOWN.get(f.name, (f.name, *GENERIC, _unit_of(f.name)))
        if isinstance(value, np.ndarray):
            out.extend(FieldSpec(f"{f.name}_{a}", f"{label} {a}{a}", "tuning", fine, coarse, lo, hi, unit)
                       for a in _AXIS)
        elif isinstance(value, bool):  # a switch (gate_repulsion): off/on, a step flips it
            out.append(FieldSpec(f.name, label, "tuning", 1.0, 1.0, 0.0, 1.0, choices=SWITCH))
        elif isinstance(value, enum.Enum):
            out.append(FieldSpec(f.name, label, "tuning", 1.0, 1.0, 0.0, len(type(value)) - 1.0,
                                 choices=tuple(str(m.value) for m in type(value))))
        elif value is None or isinstance(value, (int, float)):
            out.append(FieldSpec(f.name, label, "tuning", fine, coarse, lo, hi, unit,
                                 optional="None" in str(f.type)))
    return tuple(out)


FIELDS: tuple[FieldSpec, ...] = influence_fields() + (
    FieldSpec("dr_o", "Δr_o", "params", 0.5, 2.0, 0.0, 100.0, "m"),
    FieldSpec("dr_a", "Δr_a", "params", 0.5, 2.0, 0.0, 100.0, "m"),
    FieldSpec("speed", "speed", "params", 0.1, 1.0, 0.0, 15.0, "m/s"),
)
FIELDS_BY_KEY = {f.key: f for f in FIELDS}

# name -> field values. Milling/parallel: Couzin et al. 2002's torus (small orientation zone)
# and dynamic parallel group (large one), as in scenarios/milling.toml and parallel.toml.
PRESETS: dict[str, dict[str, float]] = {
    "milling": {"dr_o": 1.0, "dr_a": 14.0},
    "parallel": {"dr_o": 12.0, "dr_a": 14.0},
    "soft": {"K_n": 0.5, "K_e": 0.5, "K_d": 0.5, "B_n": 0.25, "B_e": 0.25, "B_d": 0.25},
    "stiff": {"K_n": 2.0, "K_e": 2.0, "K_d": 2.0, "B_n": 1.0, "B_e": 1.0, "B_d": 1.0},
}


def _matrix_key(key: str) -> tuple[str, int] | None:
    name, _, axis = key.rpartition("_")
    if axis in _AXIS and isinstance(getattr(Tuning(alpha=0.0), name, None), np.ndarray):
        return name, _AXIS[axis]
    return None


def field_value(settings: Settings, key: str) -> float:
    """The field's value as a number (a choice: its index; an unset optional: 0)."""
    spec = FIELDS_BY_KEY[key]
    if spec.target == "params":
        return settings.params.speed_m_s if key == "speed" else float(getattr(settings.params, key))
    m = _matrix_key(key)
    if m is not None:
        return float(getattr(settings.tuning, m[0])[m[1], m[1]])
    value = getattr(settings.tuning, key)
    if isinstance(value, bool):
        return float(value)
    if spec.choices:
        return float(spec.choices.index(str(value.value)))
    return 0.0 if value is None else float(value)


def with_value(settings: Settings, key: str, value: float) -> Settings:
    spec = FIELDS_BY_KEY.get(key)
    if spec is None:
        raise InvalidValue(f"unknown field {key!r}")
    value = float(value)
    if not math.isfinite(value):
        raise InvalidValue(f"{spec.label}: expected a finite number, got {value!r}")
    if not spec.minimum <= value <= spec.maximum:
        raise InvalidValue(f"{spec.label}: {value:g} is out of range [{spec.minimum:g}, {spec.maximum:g}]")
    try:
        if spec.target == "params":
            name = "speed_m_s" if key == "speed" else key
            return Settings(settings.tuning, dataclasses.replace(settings.params, **{name: value}))
        m = _matrix_key(key)
        if m is not None:
            matrix = np.array(getattr(settings.tuning, m[0]), dtype=float)
            matrix[m[1], m[1]] = value
            new: object = matrix
            key = m[0]
        elif spec.choices:
            if value != int(value):
                raise InvalidValue(f"{spec.label}: expected one of {', '.join(spec.choices)}")
            current = getattr(settings.tuning, key)
            new = bool(int(value)) if isinstance(current, bool) else type(current)(spec.choices[int(value)])
        else:
            new = None if (spec.optional and value == 0.0) else value
        return Settings(dataclasses.replace(settings.tuning, **{key: new}), settings.params)
    except ValueError as exc:  # the types' own validation
        if isinstance(exc, InvalidValue):
            raise
        raise InvalidValue(f"{spec.label}: {exc}") from None


def parse_value(text: str, label: str = "value", choices: tuple[str, ...] = ()) -> float:
    """A typed value as a number; for a choice field its name (or index) as the index."""
    if choices and text.strip() in choices:
        return float(choices.index(text.strip()))
    try:
        value = float(text.strip())
    except ValueError:
        expect = f"one of {', '.join(choices)}" if choices else "a number"
        raise InvalidValue(f"{label}: {text.strip()!r} is not {expect}") from None
    if not math.isfinite(value):
        raise InvalidValue(f"{label}: expected a finite number, got {text.strip()!r}")
    return value


@dataclass(frozen=True, slots=True, eq=False)
class Change:
    what: str  # e.g. "α 5 → 5.1", "preset soft", "undo"
    before: Settings
    after: Settings
    fields: tuple[tuple[str, float, float], ...]  # (key, old, new) for every field that moved

    @property
    def tuning_changed(self) -> bool:
        return not self.before.tuning.same_as(self.after.tuning)

    @property
    def params_changed(self) -> bool:
        return self.before.params != self.after.params


def _diff(before: Settings, after: Settings) -> tuple[tuple[str, float, float], ...]:
    out = []
    for spec in FIELDS:
        a, b = field_value(before, spec.key), field_value(after, spec.key)
        if a != b:
            out.append((spec.key, a, b))
    return tuple(out)


class TuningEditor:
    """The console's tuning state: the selected field, the current settings, an undo stack."""

    def __init__(self, settings: Settings, undo_depth: int = 200) -> None:
        self.settings = settings
        self.selected = 0
        self._undo: deque[Settings] = deque(maxlen=undo_depth)

    @property
    def field(self) -> FieldSpec:
        return FIELDS[self.selected]

    def select(self, delta: int) -> FieldSpec:
        self.selected = (self.selected + delta) % len(FIELDS)
        return self.field

    def _commit(self, what: str, after: Settings) -> Change:
        change = Change(what, self.settings, after, _diff(self.settings, after))
        self._undo.append(self.settings)
        self.settings = after
        return change

    def set(self, key: str, value: float) -> Change:
        spec = FIELDS_BY_KEY[key]
        old = field_value(self.settings, key)
        after = with_value(self.settings, key, value)
        return self._commit(f"{spec.label} {spec.text(old)} → {spec.text(value)}", after)

    def step(self, key: str, direction: int, *, coarse: bool = False) -> Change:
        spec = FIELDS_BY_KEY[key]
        old = field_value(self.settings, key)
        if spec.choices:  # a choice cycles
            return self.set(key, float((int(old) + direction) % len(spec.choices)))
        step = spec.coarse if coarse else spec.fine
        return self.set(key, round(old + direction * step, 6))

    def preset(self, name: str) -> Change:
        if name not in PRESETS:
            raise InvalidValue(f"unknown preset {name!r} (presets: {', '.join(PRESETS)})")
        after = self.settings
        for key, value in PRESETS[name].items():
            after = with_value(after, key, value)
        return self._commit(f"preset {name}", after)

    def undo(self) -> Change | None:
        if not self._undo:
            return None
        before, after = self.settings, self._undo.pop()
        self.settings = after
        return Change("undo", before, after, _diff(before, after))

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)
