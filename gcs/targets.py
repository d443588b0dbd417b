"""Targets of a fleet action: all, a selection (``1-4,7``) or a named group. Pure.

    groups = Groups.from_table({"north": [1, 2, 3, 4], "south": [5, 6, 7, 8]}, where="canyon.toml: groups")
    resolve("north", groups, heard=[1, ..., 8])          # -> [1, 2, 3, 4]
    resolve("1-3,7", groups, heard=...)                   # -> [1, 2, 3, 7]
    resolve("all", groups, heard=...)                     # -> every heard sysid

A bad target is a ``TargetError`` (a ValueError) with one line that says what was expected. A
group is a table of name -> sysids (the scenario key ``groups``, or defined live in the console).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

__all__ = ["Groups", "TargetError", "parse_selection", "resolve", "selection_text"]

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]{0,31}$")
_RANGE = re.compile(r"^(\d+)\s*-\s*(\d+)$")
MAX_SYSID = 254  # MAVLink system ids of vehicles: 1..254 (0 broadcast, 255 ground stations)


class TargetError(ValueError):
    """A target that names no vehicle we can command, or cannot be read."""


def parse_selection(text: str) -> list[int]:
    """``1-4,7`` -> [1, 2, 3, 4, 7] (sorted, no repeats). Sysids must be 1..254."""
    out: set[int] = set()
    parts = [p.strip() for p in text.split(",")]
    if not text.strip() or any(not p for p in parts):
        raise TargetError(f"{text!r}: expected sysids and ranges like 1-4,7")
    for part in parts:
        m = _RANGE.match(part)
        if m:
            lo, hi = int(m.group(1)), int(m.group(2))
            if lo > hi:
                raise TargetError(f"{part!r}: a range runs low to high (e.g. {hi}-{lo})")
        elif part.isdigit():
            lo = hi = int(part)
        else:
            raise TargetError(f"{part!r}: expected a sysid (1..{MAX_SYSID}) or a range like 1-4")
        if not (1 <= lo and hi <= MAX_SYSID):
            raise TargetError(f"{part!r}: sysids are 1..{MAX_SYSID}")
        out.update(range(lo, hi + 1))
    return sorted(out)


def selection_text(sysids: Iterable[int]) -> str:
    """[1, 2, 3, 4, 7] -> ``1-4,7`` (the inverse of ``parse_selection``)."""
    ids = sorted(set(int(s) for s in sysids))
    runs: list[str] = []
    k = 0
    while k < len(ids):
        j = k
        while j + 1 < len(ids) and ids[j + 1] == ids[j] + 1:
            j += 1
        runs.append(str(ids[k]) if j == k else f"{ids[k]}-{ids[j]}")
        k = j + 1
    return ",".join(runs)


@dataclass(frozen=True, slots=True)
class Groups:
    """Named groups of sysids, in the order they were defined (waves fly them in that order)."""

    table: tuple[tuple[str, tuple[int, ...]], ...] = ()
    _index: dict[str, tuple[int, ...]] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        index: dict[str, tuple[int, ...]] = {}
        for name, ids in self.table:
            index[name] = ids
        object.__setattr__(self, "_index", index)

    @staticmethod
    def from_table(table: Mapping[str, object], *, where: str = "groups") -> Groups:
        """Validate a TOML-style table name -> list of sysids (or a ``"1-4,7"`` string)."""
        if not isinstance(table, Mapping):
            raise TargetError(f"{where}: expected a table of name = [sysids], got {type(table).__name__}")
        rows: list[tuple[str, tuple[int, ...]]] = []
        for name, value in table.items():
            rows.append((_check_name(str(name), where), _ids(value, f"{where}.{name}")))
        return Groups(tuple(rows))

    @property
    def names(self) -> list[str]:
        return [n for n, _ in self.table]

    def get(self, name: str) -> tuple[int, ...] | None:
        return self._index.get(name)

    def with_group(self, name: str, sysids: Sequence[int]) -> Groups:
        """A copy with ``name`` (re)defined as ``sysids`` (kept in its place when it existed)."""
        name = _check_name(name, "group name")
        ids = _ids(list(sysids), f"group {name}")
        if name in self._index:
            return Groups(tuple((n, ids if n == name else v) for n, v in self.table))
        return Groups(self.table + ((name, ids),))

    def without(self, name: str) -> Groups:
        return Groups(tuple((n, v) for n, v in self.table if n != name))

    def group_of(self, sysid: int) -> str | None:
        return next((n for n, ids in self.table if sysid in ids), None)

    def to_table(self) -> dict[str, list[int]]:
        return {n: list(ids) for n, ids in self.table}


def _check_name(name: str, where: str) -> str:
    if not _NAME.match(name) or name.lower() == "all":
        raise TargetError(f"{where}: {name!r} is not a group name (letters, digits, _ or -, not 'all', "
                          "starting with a letter)")
    return name


def _ids(value: object, where: str) -> tuple[int, ...]:
    if isinstance(value, str):
        try:
            return tuple(parse_selection(value))
        except TargetError as exc:
            raise TargetError(f"{where}: {exc}") from None
    if not isinstance(value, (list, tuple)) or not value:
        raise TargetError(f"{where}: expected a non-empty list of sysids, got {value!r}")
    out: list[int] = []
    for v in value:
        if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_SYSID:
            raise TargetError(f"{where}: {v!r} is not a sysid (1..{MAX_SYSID})")
        if v in out:
            raise TargetError(f"{where}: sysid {v} listed twice")
        out.append(int(v))
    return tuple(out)


def resolve(target: str, groups: Groups, heard: Iterable[int]) -> list[int]:
    """The sysids a target names, in sysid order: ``all`` (every heard vehicle), a group name, or a
    selection. A target that names no heard vehicle is refused (nothing would be sent)."""
    text = target.strip()
    heard_set = {int(s) for s in heard}
    if text.lower() == "all":
        ids = sorted(heard_set)
        what = "all"
    elif (group := groups.get(text)) is not None:
        ids = sorted(group)
        what = f"group {text}"
    elif text and (text[0].isdigit()):
        ids = parse_selection(text)
        what = text
    else:
        known = ", ".join(groups.names) or "none defined"
        raise TargetError(f"{text!r}: expected all, sysids like 1-4,7, or a group name ({known})")
    if not any(s in heard_set for s in ids):
        raise TargetError(f"{what}: none of sysid {selection_text(ids) or '-'} is heard")
    return ids
