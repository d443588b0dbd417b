"""docs/architecture.md stays true: every room has its paragraph, the layer table holds every
room once, no file imports a room of its own layer or above, and each room's "Imports:" line
names exactly the rooms it imports (import statements and module-name strings, import_scan.py)."""

from __future__ import annotations

import functools
import re
from pathlib import Path

import pytest
from import_scan import OUR_PACKAGES, ROOT, imported_modules

DOC = ROOT / "docs" / "architecture.md"
ROOM_RE = re.compile(r"`([a-z_0-9/]+)/`")


def rooms_in_tree() -> set[str]:
    """Each top-level package, and each direct sub-package of gcs/ (``gcs`` itself: its leaf modules)."""
    rooms = {pkg for pkg in OUR_PACKAGES if (ROOT / pkg / "__init__.py").is_file()}
    rooms |= {f"gcs/{d.name}" for d in (ROOT / "gcs").iterdir() if (d / "__init__.py").is_file()}
    return rooms


def room_of_file(path: Path) -> str:
    parts = path.relative_to(ROOT).parts
    if parts[0] == "gcs" and len(parts) > 2:
        return f"gcs/{parts[1]}"
    return parts[0]


def room_of_module(name: str) -> str | None:
    parts = name.split(".")
    if parts[0] not in OUR_PACKAGES:
        return None
    if parts[0] == "gcs" and len(parts) > 1 and (ROOT / "gcs" / parts[1] / "__init__.py").is_file():
        return f"gcs/{parts[1]}"
    return parts[0]


def layers_in_doc(text: str) -> dict[str, int]:
    section = text.split("## Layers", 1)[1].split("\n## ", 1)[0]
    layers: dict[str, int] = {}
    for line in section.splitlines():
        m = re.match(r"\|\s*(\d+)\s*\|(.*)\|\s*$", line)
        if m:
            for room in ROOM_RE.findall(m.group(2)):
                assert room not in layers, f"{room}/ is in two layers of docs/architecture.md"
                layers[room] = int(m.group(1))
    return layers


def paragraphs_in_doc(text: str) -> dict[str, str]:
    section = text.split("## The rooms", 1)[1]
    out = {}
    for block in section.split("\n### ")[1:]:
        head, _, body = block.partition("\n")
        found = ROOM_RE.fullmatch(head.strip())
        assert found, f"docs/architecture.md: heading {head!r} is not a room (`path/`)"
        out[found.group(1)] = body
    return out


@functools.cache
def imports_between_rooms() -> dict[str, dict[str, list[str]]]:
    """room -> imported room -> the files (and modules) that make the arrow."""
    edges: dict[str, dict[str, list[str]]] = {}
    for pkg in OUR_PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            a = room_of_file(path)
            for name in sorted(imported_modules(path)):
                b = room_of_module(name)
                if b is not None and b != a:
                    edges.setdefault(a, {}).setdefault(b, []).append(f"{path.relative_to(ROOT)} imports {name}")
    return edges


TEXT = DOC.read_text(encoding="utf-8")


def test_every_room_has_a_layer_and_a_paragraph() -> None:
    rooms = rooms_in_tree()
    assert len(rooms) > 10
    layers = layers_in_doc(TEXT)
    paragraphs = paragraphs_in_doc(TEXT)
    assert set(layers) == rooms, f"layer table vs tree: missing {sorted(rooms - set(layers))}, " \
                                 f"not in the tree {sorted(set(layers) - rooms)}"
    assert set(paragraphs) == rooms, f"paragraphs vs tree: missing {sorted(rooms - set(paragraphs))}, " \
                                     f"not in the tree {sorted(set(paragraphs) - rooms)}"


def test_no_room_imports_its_own_layer_or_above() -> None:
    layers = layers_in_doc(TEXT)
    bad = [f"{why} (layer {layers[a]} -> {layers[b]})"
           for a, targets in imports_between_rooms().items() for b, whys in targets.items()
           if layers[a] <= layers[b] for why in whys]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("room", sorted(rooms_in_tree()))
def test_each_rooms_imports_line_is_true(room: str) -> None:
    body = paragraphs_in_doc(TEXT)[room]
    line = next((ln for ln in body.splitlines() if ln.startswith("Imports:")), None)
    assert line is not None, f"docs/architecture.md: `{room}/` has no 'Imports:' line"
    said = set(ROOM_RE.findall(line))
    actual = set(imports_between_rooms().get(room, {}))
    assert said == actual, f"`{room}/` imports {sorted(actual)}; docs/architecture.md says {sorted(said)}"


def test_the_checks_can_fail() -> None:
    # an upward arrow and a missing room are seen (the parsers read the page, not a constant)
    layers = layers_in_doc(TEXT)
    assert layers["apps"] > layers["scenarios"] > layers["gcs/loop"] > layers["gcs/link"] > layers["px4_contract"]
    broken = TEXT.replace("| 8 | `apps/` |", "| 8 | |")
    assert "apps" not in layers_in_doc(broken)
