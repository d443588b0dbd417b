"""Pure parts of the console: tuning edits, the map drawing, the grid's severities, the CLI's bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest
from console_fakes import CANYON, make_fleet, make_snapshot

from apps import console as cli
from gcs.console.map_render import MapLayers, MapView, heading_glyph, render_map
from gcs.console.model import SafetyCounter, Severity, fleet_rows, nearest_neighbour_m
from gcs.console.tuning_edit import InvalidValue, Settings, TuningEditor, field_value
from gcs.types import (
    ControllerPair,
    ControllerPose,
    CouzinParams,
    Environment,
    Tuning,
    Wall,
)


def _editor() -> TuningEditor:
    return TuningEditor(Settings(Tuning(5.0, 1.0, 0.5), CouzinParams(dr_o=6.0)))


def test_steps_presets_and_undo() -> None:
    ed = _editor()
    ed.step("alpha", 1)
    ed.step("K_e", 1, coarse=True)
    assert field_value(ed.settings, "alpha") == 5.1
    assert ed.settings.tuning.K[1, 1] == 1.5 and ed.settings.tuning.K[0, 0] == 1.0  # only that diagonal entry
    change = ed.preset("milling")
    assert change.params_changed and not change.tuning_changed and ed.settings.params.dr_o == 1.0
    ed.preset("stiff")
    assert np.array_equal(np.diag(ed.settings.tuning.B), [1.0, 1.0, 1.0])
    for _ in range(4):
        ed.undo()
    assert ed.settings.tuning.same_as(Tuning(5.0, 1.0, 0.5)) and ed.settings.params.dr_o == 6.0
    assert ed.undo() is None


@pytest.mark.parametrize(("key", "value", "why"), [
    ("alpha", -0.1, "α: -0.1 is out of range [0, 100]"), ("speed", 15.5, "speed: 15.5 is out of range [0, 15]"),
    ("dr_a", float("inf"), "Δr_a: expected a finite number, got inf"), ("K_n", -1.0, "K nn: -1 is out of range [0, 100]")])
def test_out_of_range_values_are_refused(key: str, value: float, why: str) -> None:
    ed = _editor()
    before = ed.settings
    with pytest.raises(InvalidValue, match=f"^{re.escape(why)}$"):
        ed.set(key, value)
    assert ed.settings is before and not ed.can_undo


def test_heading_glyphs() -> None:
    assert [heading_glyph(*v) for v in ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (0, 0))] == list("↑→↓←↗•")


def test_map_draws_agents_walls_with_their_gap_and_planes() -> None:
    env = Environment(walls=(Wall(10.0, 2.0, 2.0, 6.0),))
    pos = np.array([[0.0, 0.0, -10.0], [0.0, 4.0, -10.0]])
    head = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    left = ControllerPose(np.array([0.0, -6.0, -10.0]), np.array([0.0, 1.0, 0.0]), np.zeros(3), True, True, 0.0)
    pair = ControllerPair(left, ControllerPose(np.zeros(3), np.array([1.0, 0, 0]), np.zeros(3), False, False, 0.0))
    view = MapView(zoom_index=2)  # 0.5 m per dot: 1 m per column, 2 m per row
    text = render_map(40, 20, MapLayers(pos, head, ("green", "green"), pair, env), view).plain
    rows = text.split("\n")
    assert len(rows) == 20 and all(len(r) == 40 for r in rows)
    assert "↑" in text and "→" in text and "L" in text and "R" not in text  # the right hand is not tracked
    wall_rows = [r for r in rows if sum(ch != " " and "\u2800" <= ch <= "\u28ff" for ch in r) > 20]
    assert wall_rows, text
    # the view is centred on the centroid (east 2 m) at 1 m per column: the gap (east 2..6 m) is
    # columns 20..24, open between its two edge lines, and the wall is solid elsewhere
    assert len(wall_rows) == 2
    for r in wall_rows:
        assert r[21:24] == "   " and " " not in r[:20] and " " not in r[24:], r


def test_severities_and_nearest_neighbour() -> None:
    f = make_fleet(4, lost=(3,), battery_pct=10.0)
    rows = fleet_rows(make_snapshot(f), CANYON)
    assert rows[2].severity == Severity.FATAL and rows[2].cells[1].text.startswith("LOST")
    assert rows[0].cells[7].severity == Severity.ERROR  # battery 10 % < 15 %
    nn = nearest_neighbour_m(np.array([[0.0, 0, 0], [3.0, 0, 0], [np.nan, 0, 0]]), np.array([True, True, True]))
    assert nn[0] == 3.0 and nn[1] == 3.0 and np.isinf(nn[2])


def test_safety_events_count_entries() -> None:
    env = Environment(min_separation_m=1.0)
    counter = SafetyCounter()
    close = make_fleet(2, spacing_m=0.5)
    far = make_fleet(2, spacing_m=5.0)
    for fleet in (far, close, close, far, close):
        counter.update(make_snapshot(fleet), env)
    assert counter.count == 4  # two vehicles entered too-close twice


@pytest.mark.parametrize("argv", [["--embedded", "2", "--operator", "wizard"], ["--embedded", "2", "--operator", "replay"],
                                  ["--embedded", "0"], ["--embedded", "2", "--scenario", "/nonexistent.toml"], []])
def test_bad_input_exits_2(argv: list[str], capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    import argparse

    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    assert cli.run(parser.parse_args([*argv, "--out", str(tmp_path)])) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("swarmgcs console:")
