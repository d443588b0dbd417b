"""Targets (all, 1-4,7, a group), scenario groups and wave plans: pure."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gcs.loop.waves import Spacing, SpacingKind, WavePlan, plan_groups, plan_layers
from gcs.targets import Groups, TargetError, parse_selection, resolve, selection_text
from scenarios.config import ScenarioError, scenario_from_mapping

GROUPS = Groups.from_table({"north": [1, 2, 3, 4], "south": "5-8"})


def test_selection_ranges_and_singles() -> None:
    assert parse_selection("1-4,7") == [1, 2, 3, 4, 7]
    assert parse_selection(" 7 , 2-3,3") == [2, 3, 7]
    for bad, why in (("", "expected"), ("4-1", "low to high"), ("0", "1..254"), ("1-255", "1..254"),
                     ("a", "expected a sysid"), ("1,,2", "expected")):
        with pytest.raises(TargetError, match=why):
            parse_selection(bad)


@given(st.sets(st.integers(1, 254), min_size=1, max_size=40))
def test_selection_text_round_trips(ids: set[int]) -> None:
    assert parse_selection(selection_text(ids)) == sorted(ids)


def test_resolve_all_group_and_selection() -> None:
    heard = range(1, 9)
    assert resolve("all", GROUPS, heard) == list(heard)
    assert resolve("south", GROUPS, heard) == [5, 6, 7, 8]
    assert resolve("2-3,8", GROUPS, heard) == [2, 3, 8]
    with pytest.raises(TargetError, match="north, south"):
        resolve("east", GROUPS, heard)
    with pytest.raises(TargetError, match="none of sysid 20-21 is heard"):
        resolve("20-21", GROUPS, heard)


def test_groups_defined_live_keep_their_order() -> None:
    g = GROUPS.with_group("east", [9, 10]).with_group("north", [1, 2])
    assert g.names == ["north", "south", "east"] and g.get("north") == (1, 2)
    assert g.group_of(9) == "east" and g.without("east").names == ["north", "south"]
    with pytest.raises(TargetError, match="not a group name"):
        g.with_group("all", [1])
    with pytest.raises(TargetError, match="listed twice"):
        Groups.from_table({"a": [1, 1]})


def test_scenario_groups_key() -> None:
    s = scenario_from_mapping({"groups": {"left": [1, 2], "right": "3-4"}}, source="x.toml")
    assert s.groups.to_table() == {"left": [1, 2], "right": [3, 4]}
    assert scenario_from_mapping({}).groups.names == []
    with pytest.raises(ScenarioError, match=r"x.toml: groups.left: 0 is not a sysid"):
        scenario_from_mapping({"groups": {"left": [0]}}, source="x.toml")
    with pytest.raises(ScenarioError, match="x.toml: groups: expected a table"):
        scenario_from_mapping({"groups": [1]}, source="x.toml")


def test_canyon_ships_two_groups() -> None:
    from scenarios.config import load_scenario
    groups = load_scenario("canyon").groups
    assert len(groups.names) == 2 and sorted(s for _, ids in groups.table for s in ids) == list(range(1, 17))


def test_wave_plans_by_group_and_by_layer() -> None:
    plan = plan_groups(GROUPS, [1, 2, 5, 9])
    assert plan.names == ("north", "south", "rest") and plan.waves == ((1, 2), (5,), (9,))
    layers = plan_layers({1: 10.2, 2: 11.0, 3: 13.5, 4: 16.9, 5: float("nan")}, 3.0)
    assert layers.waves == ((1, 2), (3,), (4,), (5,))
    assert layers.names[0] == "layer 1 (10-13 m)" and layers.names[-1] == "altitude unknown"
    assert plan_layers({1: 10.0, 2: 20.0}, 3.0, lowest_first=False).waves == ((2,), (1,))
    with pytest.raises(ValueError, match="two waves"):
        WavePlan(("a", "b"), ((1, 2), (2,)))
    with pytest.raises(ValueError, match="no group holds"):
        plan_groups(GROUPS, [])
    with pytest.raises(ValueError, match="value > 0"):
        Spacing(SpacingKind.TIME, 0.0)
