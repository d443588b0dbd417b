"""The one-way import rules of CONTRIBUTING.md, checked on the source text."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# package path -> module prefixes it must never import
FORBIDDEN: dict[str, tuple[str, ...]] = {
    "gcs/types.py": ("gcs.", "asyncio", "pymavlink", "textual", "openvr", "vehicles", "vr_input", "scenarios"),
    "gcs/swarm": ("asyncio", "pymavlink", "mavsdk", "textual", "openvr", "gcs.link", "gcs.loop",
                  "gcs.console", "vehicles", "vr_input", "scenarios", "socket"),
    "gcs/influence": ("asyncio", "pymavlink", "mavsdk", "textual", "openvr", "gcs.link", "gcs.loop",
                      "gcs.console", "gcs.swarm", "vehicles", "vr_input", "scenarios", "socket"),
    "gcs/safety": ("asyncio", "pymavlink", "mavsdk", "textual", "openvr", "gcs.link", "gcs.loop",
                   "gcs.console", "vehicles", "vr_input", "scenarios", "socket"),
    "gcs/link": ("gcs.swarm", "gcs.influence", "gcs.console", "textual", "vr_input", "scenarios"),
    "gcs/loop": ("gcs.console", "textual", "scenarios"),
    # scenarios/ drives gcs/, never the other way round (see EXEMPT for the two front-ends)
    "gcs": ("scenarios",),
    "gcs/console": ("gcs.link", "gcs.swarm", "gcs.influence", "pymavlink", "vehicles"),
    "vehicles": ("gcs", "vr_input", "scenarios", "textual"),
    "vr_input": ("gcs.link", "gcs.loop", "gcs.console", "gcs.swarm", "pymavlink", "vehicles", "scenarios"),
    "gcs/web": ("gcs.link", "gcs.swarm", "gcs.influence", "gcs.safety", "gcs.console", "pymavlink", "textual", "vehicles"),
    "px4_contract": ("gcs", "vehicles", "vr_input", "scenarios", "numpy", "pymavlink"),
}


# command-line front-ends that read a scenario *file* for the operator (``--scenario``); they are
# entry points at the top of the stack, as scenarios/cli_run.py is, and nothing imports them
EXEMPT: dict[str, frozenset[str]] = {
    "gcs": frozenset({"gcs/console/cli.py", "gcs/web/cli.py"}),
}


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def python_files(rel: str) -> list[Path]:
    target = ROOT / rel
    if target.is_file():
        return [target]
    return sorted(target.rglob("*.py")) if target.is_dir() else []


@pytest.mark.parametrize("rel", sorted(FORBIDDEN))
def test_forbidden_imports_absent(rel: str) -> None:
    files = python_files(rel)
    bad = []
    for path in files:
        if str(path.relative_to(ROOT)) in EXEMPT.get(rel, frozenset()):
            continue
        for name in imported_modules(path):
            for prefix in FORBIDDEN[rel]:
                if name == prefix.rstrip(".") or name.startswith(prefix if prefix.endswith(".") else prefix + "."):
                    bad.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not bad, "\n".join(bad)


def test_rules_see_real_files() -> None:
    # the checker must be looking at something, or it could never fail
    assert python_files("gcs/types.py")
    assert "numpy" in imported_modules(ROOT / "gcs/types.py")


def test_no_mavutil_in_product_code() -> None:
    offenders = []
    for pkg in ("gcs", "vehicles", "vr_input", "scenarios", "px4_contract"):
        for path in python_files(pkg):
            if "pymavlink.mavutil" in imported_modules(path) or any(
                isinstance(n, ast.ImportFrom) and n.module == "pymavlink" and any(a.name == "mavutil" for a in n.names)
                for n in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
            ):
                offenders.append(str(path.relative_to(ROOT)))
    assert not offenders, offenders


def test_test_modules_have_unique_basenames() -> None:
    # pytest imports test modules by basename (rootdir-relative dirs are not packages): two
    # tests/*/test_x.py would make the whole run stop at collection
    names: dict[str, list[str]] = {}
    for path in (ROOT / "tests").rglob("*.py"):
        if path.name != "conftest.py":
            names.setdefault(path.name, []).append(str(path.relative_to(ROOT)))
    clashes = {k: v for k, v in names.items() if len(v) > 1}
    assert not clashes, clashes


# packages whose modules must not import each other in a circle, counting imports made only for
# type checking or inside functions (a circle there is still two modules that cannot be read,
# tested or changed apart)
ACYCLIC = ("vehicles", "px4_contract")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(rel: str) -> dict[str, set[str]]:
    """module -> the modules of the same package it imports (absolute imports, any depth)."""
    modules = {module_name(path): path for path in python_files(rel)}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                targets.add(node.module)
                targets.update(f"{node.module}.{alias.name}" for alias in node.names)
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle as [a, b, ..., a], or None (depth-first search, three colours)."""
    state: dict[str, int] = {}          # 1 on the current path, 2 done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (found := visit(start)):
            return found
    return None


def test_find_cycle_sees_a_circle() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


@pytest.mark.parametrize("rel", ACYCLIC)
def test_no_import_circles(rel: str) -> None:
    graph = import_graph(rel)
    assert len(graph) > 1, f"no modules found under {rel}"
    cycle = find_cycle(graph)
    assert cycle is None, f"import circle in {rel}: " + " -> ".join(cycle or ())
