"""Hostile scenario and sweep files: what tests/unit/test_scenario_config.py and
tests/scenarios/test_sweep.py do not already cover. Non-finite TOML numbers, booleans posing as
numbers, tables where scalars belong, bytes that are not UTF-8, a directory instead of a file,
random mutations of the shipped files (hypothesis), and the sweep CLI's exit status and output.
Every failure must be one line that starts with the file and names the key; nothing else may
raise, and nothing may be half-written.
"""

from __future__ import annotations

import itertools
import re
import subprocess
import sys
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from written_keys import same_value, written_keys

from scenarios.config import SCHEMA, ScenarioError, load_scenario, scenario_from_mapping
from scenarios.sweep import SweepError, load_sweep

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / "scenarios").glob("*.toml"))


def _one_line_naming(exc: Exception, path: Path, *needles: str) -> None:
    message = str(exc)
    assert "\n" not in message and message.startswith(str(path)), message
    for n in needles:
        assert n in message, message


class BadValue(NamedTuple):
    """A file whose one fault is ``key``'s value: refused as ``FILE: key: reason...``."""

    text: str
    key: str
    reason: str


# every key here is a real key (tests/unit/test_test_quality.py checks): a misspelt one would be
# refused as unknown, and the value's check would never run
BAD_VALUES = [
    BadValue("[swarm]\ndr_o = nan\n", "swarm.dr_o", "expected a finite number, got nan"),
    BadValue("[swarm]\ndr_o = inf\n", "swarm.dr_o", "expected a finite number, got inf"),
    BadValue("[swarm]\nspeed = -inf\n", "swarm.speed", "expected a finite number, got -inf"),
    # a TOML boolean is a Python int: still not a number here
    BadValue("[swarm]\ndr_o = true\n", "swarm.dr_o", "expected a finite number, got True"),
    BadValue("[swarm]\ndr_o = { a = 1 }\n", "swarm.dr_o", "expected a finite number, got {'a': 1}"),
    BadValue("[swarm]\ndr_o = [1, 2]\n", "swarm.dr_o", "expected a finite number, got [1, 2]"),
    BadValue("[vehicles]\ncount = 1e400\n", "vehicles.count", "expected an integer, got inf"),
    BadValue("[vehicles]\ncount = 99999999999999999\n", "vehicles.count", "expected an integer in [1, 100000], got 99999999999999999"),
    BadValue("[influence]\nK = [nan, 1, 1]\n", "influence.K", "expected a number, a 3-list (diagonal) or a 3x3 list of finite numbers, got [nan, 1, 1]"),
    BadValue("[influence]\nalpha = nan\n", "influence.alpha", "expected a finite number, got nan"),
    BadValue("[spawn]\ncenter_ned = [0, 0, inf]\n", "spawn.center_ned", "expected a list of 3 finite numbers [n, e, d], got [0, 0, inf]"),
    BadValue("[run]\nduration_s = -1\n", "run.duration_s", "expected a value > 0, got -1"),
    BadValue("[run]\nduration_s = nan\n", "run.duration_s", "expected a finite number, got nan"),
    BadValue("swarm = 3\n", "swarm", "expected a table"),
    BadValue("[environment]\ngeofence_min_ned = [0, 0, -10]\ngeofence_max_ned = [nan, 1, 1]\n",
             "environment.geofence_max_ned", "expected a list of 3 finite numbers [n, e, d], got [nan, 1, 1]"),
]


def _refused_for(exc: Exception, path: Path, key: str, reason: str) -> None:
    """The one-line error names the file, then the key, then the reason (in that form)."""
    message = str(exc)
    assert "\n" not in message, message
    assert message.startswith(f"{path}: {key}: {reason}"), message


@pytest.mark.parametrize("case", BAD_VALUES, ids=[c.key + ":" + c.text.split("=", 1)[-1].strip() for c in BAD_VALUES])
def test_non_finite_and_mistyped_values_are_refused_with_the_key(tmp_path: Path, case: BadValue) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(case.text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    _refused_for(info.value, path, case.key, case.reason)


def test_bytes_that_are_not_utf8_are_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "binary.toml"
    path.write_bytes(b"[swarm]\ndr_o = \xff\xfe 2\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    _one_line_naming(info.value, path)


def test_a_nul_in_a_referenced_file_name_is_a_one_line_error(tmp_path: Path) -> None:
    path = tmp_path / "sweep.toml"
    path.write_text('scenario = "\\u0000"\n[grid]\n"run.seed" = [1]\n')
    with pytest.raises(ScenarioError) as info:
        load_sweep(path)
    _one_line_naming(info.value, path)


def test_a_directory_is_a_one_line_error(tmp_path: Path) -> None:
    folder = tmp_path / "folder.toml"
    folder.mkdir()
    with pytest.raises(ScenarioError) as info:
        load_scenario(folder)
    _one_line_naming(info.value, folder)


def _mutations() -> st.SearchStrategy[tuple[int, str, str]]:
    values = st.sampled_from(["nan", "inf", "-inf", "true", "''", "'x'", "[]", "[1,2]", "{}", "-1", "0", "1e308",
                              "-1e308", "99999999999", "[nan, nan, nan]", "1", "0.5"])
    # (a NUL in a file name is finding F6b, tested on its own below)
    return st.tuples(st.integers(0, 10_000), values, st.sampled_from(["replace_value", "drop_line", "dup_line",
                                                                      "truncate", "rename_key", "flip_byte"]))


def _mutate(text: str, where: int, value: str, how: str) -> str:
    lines = text.splitlines()
    if not lines:
        return value
    i = where % len(lines)
    line = lines[i]
    if how == "replace_value" and "=" in line:
        lines[i] = line.split("=", 1)[0] + "= " + value
    elif how == "drop_line":
        del lines[i]
    elif how == "dup_line":
        lines.insert(i, line)
    elif how == "truncate":
        return text[: where % max(1, len(text))]
    elif how == "rename_key" and "=" in line:
        k, v = line.split("=", 1)
        lines[i] = k.rstrip() + "x =" + v
    elif how == "flip_byte" and line:
        j = where % len(line)
        lines[i] = line[:j] + chr((ord(line[j]) + 1 + where % 90) % 0x7F or 0x20) + line[j + 1:]
    return "\n".join(lines) + "\n"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pick=st.integers(0, 100), mutation=_mutations())
def test_mutated_scenarios_load_or_fail_in_one_line(tmp_path: Path, pick: int, mutation) -> None:
    base = SHIPPED[pick % len(SHIPPED)]
    for f in SHIPPED:  # the guided variants extend their base by a relative name
        (tmp_path / f.name).write_text(f.read_text())
    path = tmp_path / "mutated.toml"
    text = _mutate(base.read_text(), *mutation)
    path.write_text(text)
    try:
        scenario = load_scenario(path)
    except ScenarioError as exc:
        # one line, naming a file of ours (a bad base is named first; for `extends = ''` only the
        # directory is named, not the file or the key: minor finding F6c, docs/reliability.md)
        assert "\n" not in str(exc) and str(exc).startswith(str(tmp_path)), exc
        return
    # it loaded: then every key the file sets is in force as written (nothing dropped, clamped
    # or replaced by a default), and what loaded is a valid scenario again
    for key, value in written_keys(text).items():
        if key in SCHEMA:
            assert same_value(scenario.values[key], value), (key, value, scenario.values[key])
    again = scenario_from_mapping(_nested(scenario.values), source=str(path))
    assert dict(again.values) == dict(scenario.values)


def _nested(values: Mapping[str, object]) -> dict[str, dict[str, object]]:
    out: dict[str, dict[str, object]] = {}
    for key, value in values.items():
        section, _, leaf = key.partition(".")
        out.setdefault(section, {})[leaf] = value
    return out


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mutation=_mutations())
def test_mutated_sweep_files_load_or_fail_in_one_line(tmp_path: Path, mutation) -> None:
    body = (f'scenario = "{ROOT / "scenarios" / "milling.toml"}"\n[fixed]\n"run.duration_s" = 2.0\n'
            '"vehicles.count" = 8\n[grid]\n"influence.alpha" = [0.0, 2.0]\n"run.seed" = [1, 2]\n')
    path = tmp_path / "sweep.toml"
    text = _mutate(body, *mutation)
    path.write_text(text)
    try:
        plan = load_sweep(path)
    except SweepError as exc:
        _one_line_naming(exc, path)
        return
    except ScenarioError as exc:  # the base scenario's own validation, named by its file
        assert "\n" not in str(exc), exc
        return
    # it loaded: the runs are exactly the file's grid over its fixed keys, nothing dropped or added
    table = tomllib.loads(text)
    fixed, grid = table.get("fixed", {}), table["grid"]
    expected = [{**fixed, **dict(zip(grid, combo, strict=True))} for combo in itertools.product(*grid.values())]
    assert sorted(map(plan.point_id, plan.points)) == sorted(map(plan.point_id, expected)), plan.points
    assert set(plan.swept_keys) == set(grid)


# (body, what the one line says after the file: the text, or a pattern for a drawn value): the
# key, then the reason; a grid or random point's own validation names the point first
SWEEP_CASES = [
    ('[grid]\n"swarm.dr_o" = [1, nan]\n', 'point {"swarm.dr_o": NaN}: --set: swarm.dr_o: expected a finite number, got nan'),
    ('[grid]\n"swarm.fov_deg" = [90, 400]\n',
     'point {"swarm.fov_deg": 400}: --set: swarm.fov_deg: expected a value in (0, 360], got 400'),
    ('[fixed]\n"vehicles.cont" = 4\n[grid]\n"run.seed" = [1]\n',
     'point {"vehicles.cont": 4, "run.seed": 1}: --set: vehicles.cont: unknown key (did you mean \'vehicles.count\'?)'),
    ('mode = "random"\nsamples = -3\n[random]\n"swarm.dr_o" = { min = 1, max = 3 }\n',
     "samples: expected an integer >= 1, got -3"),
    ('mode = "random"\nsamples = 3\n[random]\n"swarm.dr_o" = { min = nan, max = 3 }\n',
     "random.swarm.dr_o: expected finite numbers with min <= max, got {'min': nan, 'max': 3}"),
    ('mode = "random"\nsamples = 3\n[random]\n"swarm.dr_o" = { min = -5, max = -1 }\n',
     re.compile(r'point \{"swarm.dr_o": (-[0-9.]+)\}: --set: swarm.dr_o: expected a value >= 0, got \1')),
    ('mode = "random"\nseed = -1\nsamples = 2\n[random]\n"swarm.dr_o" = { min = 1, max = 3 }\n',
     "seed: expected an integer >= 0, got -1"),
]


@pytest.mark.parametrize("body, said", SWEEP_CASES)
def test_sweep_cli_exits_2_with_file_and_key_and_writes_nothing(tmp_path: Path, body: str, said: str | re.Pattern) -> None:
    path = tmp_path / "sweep.toml"
    path.write_text(f'scenario = "{ROOT / "scenarios" / "milling.toml"}"\n' + body)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "apps.cli", "sweep", str(path), "--out", str(out), "--workers", "1"],
                          capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"swarmgcs sweep: {path}: "), proc.stderr
    rest = lines[0].removeprefix(f"swarmgcs sweep: {path}: ")
    assert (said.fullmatch(rest) if isinstance(said, re.Pattern) else rest == said), proc.stderr
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.toml"]
