"""Live tuning as pure data: the editable fields, their steps and limits, presets and undo.

A change is a new ``Settings`` (a ``Tuning`` plus ``CouzinParams``), validated by those types
and by the console's own ranges; an invalid value raises ``InvalidValue`` with a one-line message
and changes nothing.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import Literal

import numpy as np

from gcs.types import CouzinParams, Tuning

__all__ = ["FIELDS", "PRESETS", "Change", "FieldSpec", "InvalidValue", "Settings", "TuningEditor",
           "field_value", "parse_value", "with_value"]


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


FIELDS: tuple[FieldSpec, ...] = (
    FieldSpec("alpha", "α", "tuning", 0.1, 1.0, 0.0, 100.0),
    FieldSpec("K_n", "K nn", "tuning", 0.05, 0.5, 0.0, 100.0, "1/m"),
    FieldSpec("K_e", "K ee", "tuning", 0.05, 0.5, 0.0, 100.0, "1/m"),
    FieldSpec("K_d", "K dd", "tuning", 0.05, 0.5, 0.0, 100.0, "1/m"),
    FieldSpec("B_n", "B nn", "tuning", 0.05, 0.5, 0.0, 100.0, "s/m"),
    FieldSpec("B_e", "B ee", "tuning", 0.05, 0.5, 0.0, 100.0, "s/m"),
    FieldSpec("B_d", "B dd", "tuning", 0.05, 0.5, 0.0, 100.0, "s/m"),
    FieldSpec("dr_o", "Δr_o", "params", 0.5, 2.0, 0.0, 100.0, "m"),
    FieldSpec("dr_a", "Δr_a", "params", 0.5, 2.0, 0.0, 100.0, "m"),
    FieldSpec("speed", "speed", "params", 0.1, 1.0, 0.0, 15.0, "m/s"),
)
FIELDS_BY_KEY = {f.key: f for f in FIELDS}
_AXIS = {"n": 0, "e": 1, "d": 2}

# name -> field values. Milling/parallel: Couzin et al. 2002's torus (small orientation zone)
# and dynamic parallel group (large one), as in scenarios/milling.toml and parallel.toml.
PRESETS: dict[str, dict[str, float]] = {
    "milling": {"dr_o": 1.0, "dr_a": 14.0},
    "parallel": {"dr_o": 12.0, "dr_a": 14.0},
    "soft": {"K_n": 0.5, "K_e": 0.5, "K_d": 0.5, "B_n": 0.25, "B_e": 0.25, "B_d": 0.25},
    "stiff": {"K_n": 2.0, "K_e": 2.0, "K_d": 2.0, "B_n": 1.0, "B_e": 1.0, "B_d": 1.0},
}


def field_value(settings: Settings, key: str) -> float:
    if key == "alpha":
        return settings.tuning.alpha
    if key[:2] in ("K_", "B_"):
        m = settings.tuning.K if key[0] == "K" else settings.tuning.B
        i = _AXIS[key[2]]
        return float(m[i, i])
    if key == "speed":
        return settings.params.speed_m_s
    return float(getattr(settings.params, key))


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
        if key == "alpha":
            return Settings(settings.tuning.with_(alpha=value), settings.params)
        if key[:2] in ("K_", "B_"):
            name = key[0]
            m = np.array(getattr(settings.tuning, name), dtype=float)
            i = _AXIS[key[2]]
            m[i, i] = value
            return Settings(settings.tuning.with_(**{name: m}), settings.params)
        name = "speed_m_s" if key == "speed" else key
        return Settings(settings.tuning, dataclasses.replace(settings.params, **{name: value}))
    except ValueError as exc:  # the types' own validation
        raise InvalidValue(f"{spec.label}: {exc}") from None


def parse_value(text: str, label: str = "value") -> float:
    try:
        value = float(text.strip())
    except ValueError:
        raise InvalidValue(f"{label}: {text.strip()!r} is not a number") from None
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
        return self._commit(f"{spec.label} {old:g} → {value:g}", after)

    def step(self, key: str, direction: int, *, coarse: bool = False) -> Change:
        spec = FIELDS_BY_KEY[key]
        step = spec.coarse if coarse else spec.fine
        old = field_value(self.settings, key)
        new = round(old + direction * step, 6)
        return self.set(key, new)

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
