"""What a source file imports, for the import rules (test_import_rules.py) and the architecture
page's check (test_architecture.py): import statements, relative ones resolved, and the strings
that import by name."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

OUR_PACKAGES = ("apps", "gcs", "px4_contract", "scenarios", "vehicles", "vr_input")
IMPORT_CALLS = frozenset({"import_module", "__import__", "find_spec"})


def _our_module_names() -> frozenset[str]:
    names = set()
    for pkg in OUR_PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            names.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return frozenset(names)


OUR_MODULES = _our_module_names()


def _package_of(path: Path) -> list[str]:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return parts[:-1]  # a module's package; __init__.py's package is its own folder


def _string_import(text: str) -> str | None:
    """The module a string names, if it names one of ours: ``"scenarios.bench"``,
    ``"vr_input.scripted:make"`` (module:attribute); bare words (``"vehicles"``, a dict key or
    a subcommand's name) only where a call or ``-m`` says they are modules."""
    name = text.split(":", 1)[0] if text.count(":") == 1 else text
    return name if "." in name and name in OUR_MODULES else None


def imported_modules(path: Path, package: list[str] | None = None) -> set[str]:
    """Every module ``path`` imports: import statements (relative ones resolved), and the strings
    that import by name: ``importlib.import_module``/``__import__``/``find_spec`` arguments,
    the word after ``"-m"`` in an argument list, and any string naming one of our modules.
    ``package``: the module's package (default: from its place under the repository)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if node.module:
                    names.add(node.module)
                continue
            pkg = _package_of(path) if package is None else package
            base = pkg[: len(pkg) - (node.level - 1)]
            if node.module:
                names.add(".".join([*base, node.module]))
            else:  # from . import x: x may be a module
                names.update(".".join([*base, alias.name]) for alias in node.names)
        elif isinstance(node, ast.Call):
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
            if called in IMPORT_CALLS and node.args and isinstance(node.args[0], ast.Constant) \
                    and isinstance(node.args[0].value, str):
                names.add(node.args[0].value)
        elif isinstance(node, (ast.List, ast.Tuple)):
            items = node.elts
            for first, second in zip(items, items[1:], strict=False):
                if isinstance(first, ast.Constant) and first.value == "-m" and isinstance(second, ast.Constant) \
                        and isinstance(second.value, str):
                    names.add(second.value)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            found = _string_import(node.value)
            if found is not None:
                names.add(found)
    return names


def python_files(rel: str) -> list[Path]:
    target = ROOT / rel
    if target.is_file():
        return [target]
    return sorted(target.rglob("*.py")) if target.is_dir() else []
