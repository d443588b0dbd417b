"""The one-way import rules of CONTRIBUTING.md, checked on the source text."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from import_scan import ROOT, imported_modules, python_files

# package path -> module prefixes it must never import. The layers, top down (docs/architecture.md):
# apps (every command-line front-end) > scenarios > gcs/loop, gcs/console, gcs/web, gcs/chaos,
# gcs/bench > gcs/link, vr_input > gcs/swarm, gcs/influence, gcs/safety > gcs/types, px4_contract;
# vehicles beside gcs, sharing only px4_contract and the wire. Nothing imports apps.
FORBIDDEN: dict[str, tuple[str, ...]] = {
    "gcs/types.py": ("gcs.", "asyncio", "pymavlink", "textual", "openvr", "vehicles", "vr_input", "scenarios", "apps"),
    "gcs/swarm": ("asyncio", "pymavlink", "mavsdk", "textual", "openvr", "gcs.link", "gcs.loop",
                  "gcs.console", "vehicles", "vr_input", "scenarios", "socket", "apps"),
    "gcs/influence": ("asyncio", "pymavlink", "mavsdk", "textual", "openvr", "gcs.link", "gcs.loop",
                      "gcs.console", "gcs.swarm", "vehicles", "vr_input", "scenarios", "socket", "apps"),
    "gcs/safety": ("asyncio", "pymavlink", "mavsdk", "textual", "openvr", "gcs.link", "gcs.loop",
                   "gcs.console", "vehicles", "vr_input", "scenarios", "socket", "apps"),
    "gcs/link": ("gcs.swarm", "gcs.influence", "gcs.console", "textual", "vr_input", "scenarios", "apps"),
    "gcs/loop": ("gcs.console", "textual", "scenarios", "apps"),
    # scenarios/ drives gcs/, never the other way round; no exemption: the front-ends that read a
    # scenario file for the operator (console, view) live in apps/
    "gcs": ("scenarios", "apps"),
    "gcs/console": ("gcs.link", "gcs.swarm", "gcs.influence", "pymavlink", "vehicles", "apps"),
    "vehicles": ("gcs", "vr_input", "scenarios", "textual", "apps"),
    "vr_input": ("gcs.link", "gcs.loop", "gcs.console", "gcs.swarm", "pymavlink", "vehicles", "scenarios", "apps"),
    "gcs/web": ("gcs.link", "gcs.swarm", "gcs.influence", "gcs.safety", "gcs.console", "pymavlink", "textual", "vehicles",
                "apps"),
    "px4_contract": ("gcs", "vehicles", "vr_input", "scenarios", "numpy", "pymavlink", "apps"),
    "scenarios": ("apps",),
}

def _breaks(name: str, prefix: str) -> bool:
    return name == prefix.rstrip(".") or name.startswith(prefix if prefix.endswith(".") else prefix + ".")


@pytest.mark.parametrize("rel", sorted(FORBIDDEN))
def test_forbidden_imports_absent(rel: str) -> None:
    files = python_files(rel)
    assert files, f"no files under {rel}"
    bad = []
    for path in files:
        for name in imported_modules(path):
            for prefix in FORBIDDEN[rel]:
                if _breaks(name, prefix):
                    bad.append(f"{path.relative_to(ROOT)} imports {name}")
    assert not bad, "\n".join(bad)


def test_rules_see_string_and_relative_imports(tmp_path: Path) -> None:
    # each way of importing by name is seen, or the rule could be passed through a string
    probe = tmp_path / "probe.py"  # read as if it were gcs/console/probe.py
    probe.write_text(
        "import importlib, sys\n"
        "from ..loop import api\n"
        "from . import port\n"
        "importlib.import_module('scenarios.config')\n"
        "__import__('apps.cli')\n"
        "ARGV = [sys.executable, '-m', 'apps.cli', 'vehicles']\n"
        "TABLE = {'run': 'scenarios.run', 'op': 'vr_input.scripted:make'}\n"
        "NOT_A_MODULE = {'vehicles': 1, 'gcs.nothing_here': 2}\n", encoding="utf-8")
    got = imported_modules(probe, package=["gcs", "console"])
    assert {"gcs.loop", "gcs.console.port", "scenarios.config", "apps.cli", "scenarios.run",
            "vr_input.scripted"} <= got
    assert "vehicles" not in got and "gcs.nothing_here" not in got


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
ACYCLIC = ("apps", "vehicles", "px4_contract", "scenarios")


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
                submodules = {f"{node.module}.{alias.name}" for alias in node.names} & modules.keys()
                targets.update(submodules)
                if len(submodules) < len(node.names):    # some names are the module's own
                    targets.add(node.module)
        # a module's own packages are not its peers: ``from vehicles import geofence`` runs
        # vehicles/__init__.py first, whatever imports what
        graph[name] = {t for t in targets if t in modules and t != name and not name.startswith(t + ".")}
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
