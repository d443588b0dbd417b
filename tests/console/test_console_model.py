"""Pure parts of the console: tuning edits, the map drawing, the grid's severities, the CLI's bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest
from console_fakes import CANYON, make_fleet, make_snapshot

from apps import console as cli
from gcs.console.map_render import MapLayers, MapView, heading_glyph, render_map
from gcs.console.model import SafetyCounter, Severity, SwarmSummary, fleet_rows, nearest_neighbour_m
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


def test_every_influence_key_is_a_field_the_bound_and_the_sign_too() -> None:
    import dataclasses

    from gcs.console.tuning_edit import FIELDS, influence_fields

    keys = {f.key for f in FIELDS}
    for f in dataclasses.fields(Tuning):  # each key of Tuning, a matrix as its diagonal
        assert f.name in keys or {f"{f.name}_n", f"{f.name}_e", f"{f.name}_d"} <= keys, f.name
    ed = _editor()
    ed.set("u_max", 0.3)
    assert ed.settings.tuning.u_max == 0.3
    change = ed.set("u_max", 0.0)  # 0 is "no bound"
    assert ed.settings.tuning.u_max is None and change.what == "u_max 0.3 → off"
    change = ed.step("sign", 1)
    assert str(ed.settings.tuning.sign) == "literal" and change.what == "sign restoring → literal"
    ed.step("sign", 1)
    assert str(ed.settings.tuning.sign) == "restoring"  # a choice cycles
    change = ed.step("gate_repulsion", 1)  # a bool key is a switch, not a number stepped by 0.1
    assert ed.settings.tuning.gate_repulsion is True and change.what == "gate_repulsion off → on"
    ed.step("gate_repulsion", 1)
    assert ed.settings.tuning.gate_repulsion is False
    # a key the science adds to Tuning shows up with generic steps and a unit from its name
    @dataclasses.dataclass(frozen=True)
    class Wider(Tuning.__mro__[0]):  # type: ignore[misc]
        stroke_m: float | None = None

    import gcs.console.tuning_edit as te

    real = te.Tuning
    te.Tuning = Wider  # type: ignore[misc]
    try:
        stroke = next(f for f in influence_fields() if f.key == "stroke_m")
    finally:
        te.Tuning = real  # type: ignore[misc]
    assert stroke.unit == "m" and stroke.optional and stroke.fine == te.GENERIC[0]


def test_the_map_opens_on_the_swarm_and_the_wall_and_draws_the_push() -> None:
    from gcs.console.map_render import PUSH_STYLE, fit_zoom_index

    # the new user: the swarm 40 m short of the canyon wall, 200x55 terminal (map ~ 110x25)
    env = Environment(walls=(Wall(40.0, 4.0, -4.0, 4.0),))
    pos = np.array([[0.0, 0.0, -10.0], [2.0, 1.0, -10.0], [-2.0, -1.0, -10.0]])
    k = fit_zoom_index(110, 25, (0.0, 0.0), pos, env)
    assert 25 * 2 * MapView().__class__(zoom_index=k).m_per_dot >= 42.0 + 6.0  # the far face, and a margin
    assert k == 0 or 25 * 2 * MapView(zoom_index=k - 1).m_per_dot < 48.0  # the closest zoom that does
    view = MapView()
    layers = MapLayers(pos, np.tile([1.0, 0, 0], (3, 1)), ("bold green",) * 3, None, env,
                       push_ned=np.array([0.0, 0.3, 0.0]))
    text = render_map(110, 25, layers, view)
    assert view.zoom_index == k and view.auto
    assert any(PUSH_STYLE in str(span.style) for span in text.spans)  # the push arrow
    assert "→" in text.plain  # its head points east
    view.zoom(-1)  # a hand zoom turns the automatic one off
    render_map(110, 25, layers, view)
    assert not view.auto and view.zoom_index == k - 1


def test_aid_labels_say_what_each_key_does_and_where_the_push_goes() -> None:
    from gcs.console.aids_text import direction_name, hand_key_help, push_text

    assert hand_key_help(np.array([0.0, 1.0, 0.0])) == (
        "faces E: a/d move it across (pull changes); w/s r/f slide it (no effect)")
    assert hand_key_help(np.array([1.0, 0.0, 0.0])).startswith("faces N: w/s move it across")
    assert hand_key_help(np.array([0.0, 1.0, 0.0]), yaw_deg=90.0).startswith("faces E: w/s move it across")
    assert push_text(np.array([0.2, 0.2, 0.0])) == "swarm pushed NE, |α·ū| 0.28" and push_text(None) == "no push"
    assert direction_name(np.array([0.0, 0.0, 1.0])) == "down"


def test_the_plane_says_where_it_stands_from_the_swarm() -> None:
    from gcs.console.aids_text import plane_offset_text

    c = np.array([0.0, 0.0, -10.0])
    north = np.array([1.0, 0.0, 0.0])
    assert plane_offset_text(north, c + [5.4, 3.0, 0.0], c) == "plane 5.4 m N of the swarm"  # sliding: no change
    assert plane_offset_text(north, c - [2.0, 0.0, 0.0], c) == "plane 2.0 m S of the swarm"
    assert plane_offset_text(np.array([0.0, 1.0, 0.0]), c + [9.0, 0.01, 0.0], c) == "plane at the swarm"
    assert plane_offset_text(north, c, np.full(3, np.nan)) == ""


def test_the_swarm_panel_shows_the_sciences_figures_or_the_autonomy_ones() -> None:
    import dataclasses
    from types import SimpleNamespace

    from gcs.console.widgets.swarm_panel import autonomy_line
    from gcs.loop.aids import live_figures

    base = SwarmSummary(0.0, 1, 4, 4, 4, 0.5, 0.5, np.zeros(3), 2.0, 0.3, 0.77)
    assert autonomy_line(base) == "autonomy 0.77   |α u| mean 0.30"  # before the science: its own figures
    live = dataclasses.replace(base, live=(("turn agree", 0.9), ("intrusion", None), ("bound binds", 0.25)))
    assert autonomy_line(live) == "turn agree 0.90   intrusion –   bound binds 0.25   autonomy 0.77"
    m = np.array([True, True, True, False])
    tick = SimpleNamespace(turn_cos=np.array([1.0, 0.8, np.nan, -1.0]), bound=np.array([True, False, False, True]),
                           desired_ned=np.tile([1.0, 0, 0], (4, 1)), alpha_u_ned=np.tile([0.2, 0, 0], (4, 1)))
    got = live_figures(tick, m, influenced=True)
    assert got["turn_agreement"] == pytest.approx(0.9) and got["bound_bind_fraction"] == pytest.approx(1 / 3)
    intrusion = got["intrusion_median"]  # a push the same for every member intrudes nothing
    assert intrusion is None or intrusion == pytest.approx(0.0, abs=1e-12)
    assert set(live_figures(tick, m, influenced=False).values()) == {None}
    assert set(live_figures(SimpleNamespace(), m, influenced=True).values()) == {None}  # a tick without them


def test_pulled_toward_solid_counts_members_pushed_into_a_wall() -> None:
    from gcs.loop.aids import mean_push_ned, pulled_toward_solid

    wall = Wall(10.0, 2.0, -3.0, 3.0)  # solid for east <= -3 or >= 3, north 9..11
    pos = np.array([[5.0, 8.0, -5.0], [5.0, 8.0, -5.0], [5.0, 0.0, -5.0], [30.0, 8.0, -5.0], [5.0, 8.0, -5.0],
                    [10.0, 0.0, -5.0]])
    push = np.array([[0.3, 0.0, 0], [-0.3, 0.0, 0], [0.3, 0.0, 0], [0.3, 0.0, 0], [0.01, 0.0, 0], [0.0, 0.3, 0]])
    got = pulled_toward_solid(pos, push, np.ones(6, bool), (wall,))
    # at the face / away from it / through the gap / far past the wall / too weak a push /
    # in the gap, pushed sideways into its edge 3 m away
    assert got.tolist() == [True, False, False, False, False, True]
    assert not pulled_toward_solid(pos, push, np.zeros(6, bool), (wall,)).any()  # members only
    assert np.allclose(mean_push_ned(push[:4], np.array([True, True, False, False])), 0.0)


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


@pytest.mark.parametrize("argv, says", [
    (["--embedded", "2", "--operator", "wizard"], "--operator"), (["--embedded", "2", "--operator", "replay"], "FILE"),
    (["--embedded", "0"], "--embedded"), (["--embedded", "2", "--scenario", "/nonexistent.toml"], "nonexistent"),
    ([], "--embedded N"), (["--embedded", "2", "--operator", "gamepad"], "add --web"),
    (["--embedded", "2", "--operator", "webxr"], "add --web"),
    (["--embedded", "2", "--operator", "gamepad", "usb"], "evdev [DEVICE]"),
    (["--backend", "kinematic", "--operator", "keyboard"], "add --scenario"),
    (["--backend", "kinematic", "--scenario", "canyon", "--embedded", "2"], "no vehicles"),
    (["--backend", "kinematic", "--scenario", "canyon", "--operator", "gamepad"], "mavlink backend"),
    (["--backend", "kinematic", "--scenario", "canyon", "--ticklog-segment-mb", "8"],
     "--ticklog-segment-mb: for the mavlink backend; --backend kinematic writes no tlogs and no tick log"),
    (["--backend", "kinematic", "--scenario", "canyon", "--tlog-segment-mb", "8", "--tlog-budget-mb", "9"],
     "--tlog-segment-mb, --tlog-budget-mb: for the mavlink backend"),
    (["--embedded", "2", "--ticklog-budget-mb", "50"], "--ticklog-budget-mb needs --ticklog-segment-mb"),
    (["--embedded", "2", "--ticklog-segment-mb", "nan"], "--ticklog-segment-mb: expected a number of MB > 0, got nan")])
def test_bad_input_exits_2(argv: list[str], says: str, capsys: pytest.CaptureFixture[str], tmp_path) -> None:
    import argparse

    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    assert cli.run(parser.parse_args([*argv, "--out", str(tmp_path)])) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("swarmgcs console:") and says in err[0], err


def test_the_console_records_its_operators_samples(tmp_path) -> None:
    from gcs.console.port_config import SourceTap
    from gcs.types import SwarmView
    from vr_input import ReplaySource, make_source

    src = make_source({"kind": "hold", "pos_ned": [5.0, 0.0, -10.0]}, environment=Environment(), seed=0)
    tap = SourceTap(src, "hold", record=tmp_path / "inputs.jsonl", header={"scenario": "canyon_milling", "seed": 3,
                                                                            "source": "spoofed", "made": "now"})
    view = SwarmView(0.0, np.zeros((2, 3)), np.zeros((2, 3)), Environment())
    pairs = [tap.sample(0.1 * k, view) for k in range(5)]
    assert not (tmp_path / "inputs.jsonl").exists()  # written as .part until closed
    tap.close()
    replay = ReplaySource(tmp_path / "inputs.jsonl")
    assert replay.header["source"] == "hold" and tap.last_pair is pairs[-1]  # the format's own fields win
    assert (replay.header["scenario"], replay.header["seed"], replay.header["made"]) == ("canyon_milling", 3, "now")
    assert all(np.array_equal(replay.sample(0.1 * k, view).right.pos_ned, p.right.pos_ned) for k, p in enumerate(pairs))


def test_the_log_sizes_reach_the_loop_and_the_link(tmp_path) -> None:
    import argparse

    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    cfg, _, run_dir = cli.build(parser.parse_args(["--embedded", "2", "--out", str(tmp_path), "--ticklog-segment-mb",
                                                   "8", "--ticklog-budget-mb", "64", "--tlog-segment-mb", "4",
                                                   "--tlog-budget-mb", "32"]))
    loop, link = cfg.gcs.loop, cfg.gcs.link
    assert (loop.log_segment_mb, loop.log_budget_mb, loop.log_path) == (8.0, 64.0, run_dir / "ticks.jsonl")
    assert (link.tlog_segment_mb, link.tlog_budget_mb, link.tlog_dir) == (4.0, 32.0, run_dir / "tlogs")
