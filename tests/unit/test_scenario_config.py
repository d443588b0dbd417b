"""Scenario files: defaults, validation and the one-line errors."""

from __future__ import annotations

import subprocess
import sys
import tomllib

from gcs.targets import Groups
from pathlib import Path

import numpy as np
import pytest
from vr_input import make_source

from written_keys import same_value, written_keys

from scenarios.catalog import shipped_names
from scenarios.config import SCHEMA, ScenarioError, load_scenario, parse_overrides, scenario_from_mapping

ROOT = Path(__file__).resolve().parents[2]


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_empty_file_takes_every_default(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, ""))
    for key, spec in SCHEMA.items():
        assert s.values[key] == spec.default, key
    assert s.n_agents == 16 and s.tuning.alpha == 0.0
    np.testing.assert_array_equal(s.tuning.B, 0.5 * np.eye(3))
    assert s.operator == {"kind": "none"}


SHIPPED = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))


def test_every_shipped_scenario_is_tested_and_in_the_catalog() -> None:
    assert len(SHIPPED) >= 8, SHIPPED
    assert shipped_names() == SHIPPED  # the package data the CLI finds by name are these files


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenarios_load(name: str) -> None:
    """Each shipped file loads, by path and by name, with every key it (and its base) sets in
    force as written, and its operator can be built."""
    path = ROOT / "scenarios" / f"{name}.toml"
    s = load_scenario(path)
    assert dict(load_scenario(name).values) == dict(s.values)
    text = path.read_text(encoding="utf-8")
    base = tomllib.loads(text).get("extends")
    own = written_keys(text)
    inherited = written_keys((ROOT / "scenarios" / base).read_text(encoding="utf-8")) if base else {}
    if any(k.startswith("operator.") for k in own):  # an [operator] table replaces the base's whole
        inherited = {k: v for k, v in inherited.items() if not k.startswith("operator.")}
    written = {**inherited, **own}
    assert written, f"{name}: sets nothing"
    for key, value in written.items():
        if key.startswith("groups."):  # [groups] is its own table (gcs.targets), not a scenario key
            assert dict(s.groups.table)[key.removeprefix("groups.")] == Groups.from_table({"g": value}).table[0][1], key
            continue
        assert key in SCHEMA or key.startswith("operator."), key
        assert same_value(s.values[key], value), (key, value, s.values[key])
    assert s.n_agents == s.values["vehicles.count"] and s.name == name
    source = make_source(s.operator, environment=s.environment, seed=s.seed) if s.operator["kind"] != "none" else None
    if source is not None:
        source.close()


def test_canyon_has_a_wall_with_a_gap() -> None:
    s = load_scenario(ROOT / "scenarios" / "canyon.toml")
    (wall,) = s.environment.walls
    assert wall.gap_east_max_m > wall.gap_east_min_m
    assert s.environment.ground


@pytest.mark.parametrize(
    "text, needle",
    [
        ("[swarm]\ndr_oo = 2\n", "swarm.dr_oo: unknown key (did you mean 'swarm.dr_o'?)"),
        ("[swam]\ndr_o = 2\n", "swam: unknown section (did you mean 'swarm'?)"),
        ("[swarm]\ndr_o = 'wide'\n", "swarm.dr_o: expected a finite number, got 'wide'"),
        ("[swarm]\ndr_o = -1\n", "swarm.dr_o: expected a value >= 0"),
        ("[swarm]\nfov_deg = 400\n", "swarm.fov_deg: expected a value in (0, 360]"),
        ("[vehicles]\ncount = 2.5\n", "vehicles.count: expected an integer"),
        ("[vehicles]\ncount = 0\n", "vehicles.count: expected an integer in [1, 100000]"),
        ("[environment]\nground = 'yes'\n", "environment.ground: expected true or false"),
        ("[influence]\nK = [1, 2]\n", "influence.K: expected a number, a 3-list"),
        ("[influence]\nalpha = -5\n", "influence.alpha: expected a value >= 0"),
        ("[influence]\nsign = 'restorin'\n", "did you mean 'restoring'"),
        ("[spawn]\ncenter_ned = [0, 0]\n", "spawn.center_ned: expected a list of 3 finite numbers"),
        ("[spawn]\ndensity = 0.1\nradius_m = 3\n", "spawn.radius_m: set either spawn.density or spawn.radius_m"),
        ("[[environment.walls]]\nthickness_m = 1\n", "environment.walls[0].north_m: required"),
        ("[[environment.walls]]\nnorth_m = 5\ngap_east_mn_m = 1\n", "environment.walls[0].gap_east_mn_m: unknown key (did you mean 'gap_east_min_m'?)"),
        ("[[environment.walls]]\nnorth_m = 5\ngap_east_min_m = 3\ngap_east_max_m = 1\n", "gap_east_max_m: expected a value greater"),
        ("[environment]\ngeofence_min_ned = [0, 0, -10]\n", "geofence needs both"),
        ("[environment]\nground = true\nceiling_d_m = 5\n", "environment.ceiling_d_m: expected the ceiling above the ground"),
        ("[operator]\nkind = 'telepathy'\n", "operator.kind: expected one of"),
        ("[operator]\nkind = 'pulse'\ntimes_s = [1]\naxiss = 'north'\n", "operator.axiss: not a key of operator kind 'pulse' (did you mean 'axis'?)"),
        ("[operator]\nkind = 'pulse'\n", "operator.times_s: required"),
        ("[operator]\nkind = 'pulse'\ntimes_s = [1]\naxis = 'sideways'\n", "operator.axis"),
        ("[run\n", "not valid TOML"),
    ],
)
def test_bad_input_names_file_key_and_expectation(tmp_path: Path, text: str, needle: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(path)), message
    assert needle in message, message


def test_missing_file() -> None:
    with pytest.raises(ScenarioError, match="nope.toml: file not found"):
        load_scenario("nope.toml")


def test_overrides_are_toml_values_and_validated(tmp_path: Path) -> None:
    ov = parse_overrides(["swarm.dr_o=2", "vehicles.count=100", "influence.K=[1, 2, 3]", "environment.ground=true"])
    assert ov == {"swarm.dr_o": 2, "vehicles.count": 100, "influence.K": [1, 2, 3], "environment.ground": True}
    s = load_scenario(write(tmp_path, "[swarm]\ndr_o = 9\n"), ov)
    assert s.couzin.dr_o == 2.0 and s.n_agents == 100
    np.testing.assert_array_equal(s.tuning.K, np.diag([1.0, 2.0, 3.0]))
    with pytest.raises(ScenarioError, match="--set: swarm.dro: unknown key"):
        scenario_from_mapping({}, overrides=parse_overrides(["swarm.dro=2"]))
    with pytest.raises(ScenarioError, match="expected KEY=VALUE"):
        parse_overrides(["swarm.dr_o"])


def test_matrix_forms() -> None:
    s = scenario_from_mapping({"influence": {"K": 2.0, "B": [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]}})
    np.testing.assert_array_equal(s.tuning.K, 2 * np.eye(3))
    assert s.tuning.B[0, 1] == 0.1


def test_spawn_radius_from_density() -> None:
    s = scenario_from_mapping({"vehicles": {"count": 100}, "spawn": {"density": 0.1}})
    volume = 4 / 3 * np.pi * s.spawn_radius_m**3
    assert volume * 0.1 == pytest.approx(100)


def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path: Path) -> None:
    path = write(tmp_path, "[swarm]\ndr_o = 'x'\n")
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "apps.cli", "run", str(path), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "swarm.dr_o" in lines[0] and str(path) in lines[0]
    assert not out.exists()
    assert not any(p.name.startswith(".out") for p in tmp_path.iterdir())


def test_docs_list_every_key() -> None:
    from scenarios.schema_doc import BEGIN, END, key_table

    text = (ROOT / "docs" / "scenarios.md").read_text()
    embedded = text.split(BEGIN, 1)[1].split(END, 1)[0].strip()
    assert embedded == key_table(), "docs/scenarios.md is stale: regenerate with python -m scenarios.schema_doc"


def test_extends_merges_over_the_base(tmp_path: Path) -> None:
    (tmp_path / "base.toml").write_text("[swarm]\ndr_o = 3\nspeed = 2\n[operator]\nkind = 'pulse'\ntimes_s = [1]\n")
    (tmp_path / "child.toml").write_text("extends = 'base.toml'\n[swarm]\nspeed = 5\n[operator]\nkind = 'hold'\n")
    s = load_scenario(tmp_path / "child.toml")
    assert s.couzin.dr_o == 3 and s.couzin.speed_m_s == 5
    assert s.operator["kind"] == "hold" and "times_s" not in s.operator  # a new kind replaces the table


def test_extends_errors(tmp_path: Path) -> None:
    (tmp_path / "a.toml").write_text("extends = 'b.toml'\n")
    (tmp_path / "b.toml").write_text("extends = 'a.toml'\n")
    with pytest.raises(ScenarioError, match="extends: 'a.toml' extends itself"):
        load_scenario(tmp_path / "a.toml")
    (tmp_path / "c.toml").write_text("extends = 'gone.toml'\n")
    with pytest.raises(ScenarioError, match=r"gone.toml: file not found \(extended by"):
        load_scenario(tmp_path / "c.toml")


@pytest.mark.parametrize("name", ["milling_guided", "parallel_guided", "pulse"])
def test_guided_variants_load(name: str) -> None:
    s = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    assert s.tuning.alpha == 5.0 and s.operator["kind"] == "pulse"
