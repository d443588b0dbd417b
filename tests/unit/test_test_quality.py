"""Checks on the tests themselves: patterns that let a test pass for the wrong reason.

* An expected error must say which one: ``pytest.raises(X)`` takes ``match=`` or the test reads
  the exception it caught (``as info`` ... ``info.value``). A bare ``raises(ValueError)`` passes on
  any ValueError, the one the test meant or another raised on the way.
* A test that asserts when something fails must assert when it succeeds too: a ``try`` whose
  ``except`` asserts needs an assertion in its body or its ``else`` (the fuzzers of
  tests/hostile checked only what failed to load).
* A bad-value case (a ``BadValue(text, key, reason)`` in a module-level ``BAD_*`` table) is
  about a real key's value: the key is a scenario key or section the text sets, and the reason
  is not "unknown key" (``swarm.speed_m_s = -inf`` was refused as an unknown key, so the
  check on -inf it was written for never ran).
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest
from import_scan import ROOT

from scenarios.config import SCHEMA, SECTIONS

TESTS = sorted((ROOT / "tests").rglob("test_*.py"))
ASSERTING_CALLS = ("assert", "_one_line", "_refused", "fail", "check")


def _called(node: ast.Call) -> str:
    f = node.func
    return f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""


def _asserts(nodes: list[ast.stmt], *, raising: bool = True) -> bool:
    """Whether the statements check something: an assert, an asserting helper, or (``raising``) a raise."""
    return any(isinstance(n, ast.Assert) or (isinstance(n, ast.Call) and _called(n).lstrip("_").startswith(
        tuple(c.lstrip("_") for c in ASSERTING_CALLS))) or (raising and isinstance(n, ast.Raise))
               for s in nodes for n in ast.walk(s))


def _functions(tree: ast.AST) -> list[ast.FunctionDef | ast.AsyncFunctionDef]:
    return [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]


def _source(path: Path) -> tuple[str, str]:
    return path.read_text(encoding="utf-8"), str(path.relative_to(ROOT))


def bare_raises(source: str, where: str) -> list[str]:
    out = []
    for fn in _functions(ast.parse(source)):
        for node in ast.walk(fn):
            if not isinstance(node, (ast.With, ast.AsyncWith)):
                continue
            for item in node.items:
                c = item.context_expr
                if not (isinstance(c, ast.Call) and _called(c) == "raises"):
                    continue
                if any(k.arg == "match" for k in c.keywords):
                    continue
                name = item.optional_vars.id if isinstance(item.optional_vars, ast.Name) else None
                used = name is not None and any(isinstance(n, ast.Name) and n.id == name and n is not item.optional_vars
                                                for n in ast.walk(fn))
                if not used:
                    out.append(f"{where}:{node.lineno}: pytest.raises({ast.unparse(c.args[0]) if c.args else ''}) "
                               "without match= or a look at the exception")
    return out


def one_sided_tries(source: str, where: str) -> list[str]:
    out = []
    for fn in _functions(ast.parse(source)):
        if not fn.name.startswith("test"):
            continue
        for node in ast.walk(fn):
            # (a handler that only re-raises, with more context, is not a check of the failure)
            if not (isinstance(node, ast.Try) and any(_asserts(h.body, raising=False) for h in node.handlers)):
                continue
            after = fn.body[fn.body.index(node) + 1:] if node in fn.body else []  # what follows the try
            if not _asserts(node.body) and not _asserts(node.orelse) and not _asserts(after):
                out.append(f"{where}:{node.lineno}: {fn.name} asserts only when the try fails")
    return out


def bad_value_cases(path: Path) -> list[tuple[int, str, str, str]]:
    """(line, text, key, reason) of every BadValue(...) in a module-level BAD_* table."""
    cases = []
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id.startswith("BAD_") for t in node.targets):
            for call in ast.walk(node.value):
                if isinstance(call, ast.Call) and _called(call) == "BadValue":
                    text, key, reason = (ast.literal_eval(a) for a in call.args)
                    cases.append((call.lineno, text, key, reason))
    return cases


def bad_value_problems(text: str, key: str, reason: str) -> list[str]:
    problems = []
    table = tomllib.loads(text)
    sets = {section for section in table} | {f"{s}.{k}" for s, body in table.items() if isinstance(body, dict)
                                            for k in body}
    if key not in SCHEMA and key not in SECTIONS:
        problems.append(f"{key!r} is no scenario key or section: the file is refused for an unknown key")
    if key not in sets:
        problems.append(f"the text does not set {key!r}")
    if "unknown" in reason:
        problems.append(f"the reason {reason!r} is not about the value")
    for k in sets - {key}:
        if "." in k and k not in SCHEMA:
            problems.append(f"the text also sets {k!r}, no scenario key")
    return problems


def test_expected_errors_name_what_they_expect() -> None:
    bad = [line for path in TESTS for line in bare_raises(*_source(path))]
    assert not bad, "\n".join(bad)


def test_tests_assert_on_both_outcomes_of_a_try() -> None:
    bad = [line for path in TESTS for line in one_sided_tries(*_source(path))]
    assert not bad, "\n".join(bad)


def test_bad_value_cases_are_about_a_real_keys_value() -> None:
    cases = [(path, *c) for path in TESTS for c in bad_value_cases(path)]
    assert len(cases) >= 10, "no BAD_* tables of BadValue cases found (tests/hostile/test_bad_files.py)"
    bad = [f"{path.relative_to(ROOT)}:{line}: {p}" for path, line, text, key, reason in cases
           for p in bad_value_problems(text, key, reason)]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("source, problem", [
    ("import pytest\ndef test_x():\n    with pytest.raises(ValueError):\n        int('x')\n", "bare"),
    ("def test_x():\n    try:\n        f()\n    except ValueError as e:\n        assert 'x' in str(e)\n", "one-sided"),
])
def test_the_checks_see_what_they_look_for(source: str, problem: str) -> None:
    found = (bare_raises if problem == "bare" else one_sided_tries)(source, "probe.py")
    assert len(found) == 1, found
    fixed = source.replace("ValueError)", "ValueError, match='x')").replace(
        "        f()\n", "        f()\n        assert False\n")
    assert not (bare_raises if problem == "bare" else one_sided_tries)(fixed, "probe.py")


def test_the_bad_value_check_sees_an_unknown_key() -> None:
    assert bad_value_problems("[swarm]\nspeed_m_s = -inf\n", "swarm.speed_m_s", "expected a finite number")
    assert not bad_value_problems("[swarm]\nspeed = -inf\n", "swarm.speed", "expected a finite number, got -inf")
