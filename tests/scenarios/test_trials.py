"""The trial protocol, reduced: two scripted operators x three trials on a small canyon, each run
in its own directory and replayable to the same metrics, the NASA-TLX saved beside a run, and the
report's CSV, summary and figure with the scripted baseline row; bad input is one line and exit 2."""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from apps import trial as trial_cli
from scenarios.run import execute
from scenarios.trial import PRACTICE_SEED, TLX_KEYS, TRIAL_SEEDS, TlxError, TrialError, ask_tlx, run_protocol, write_report
from scenarios.trial.report import baseline_kind
from scenarios.trial.runner import metrics_from_ticklog

# the shipped canyon, smaller and shorter: 8 agents reach the wall and pass it in about 23 s
SMALL = """extends = "{base}"
[vehicles]
count = 8
[run]
duration_s = 30.0
"""


@pytest.fixture(scope="module")
def small_canyon(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from scenarios.catalog import resolve_scenario

    path = tmp_path_factory.mktemp("scenario") / "small_canyon.toml"
    path.write_text(SMALL.format(base=resolve_scenario("canyon")), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def trials(small_canyon: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("trials")
    answers = iter(["55", "abc", "20", "70", "30", "60", "40"] * 4)  # one bad answer, asked again
    said: list[str] = []
    first = run_protocol(small_canyon, operator={"kind": "canyon"}, subject="S01", trials=3, out=out, tlx=True,
                         ask=lambda q: next(answers), say=said.append)
    second = run_protocol(small_canyon, operator={"kind": "hold", "hands": "right", "relative_to": "centroid",
                                                  "pos_ned": [6.0, 0.0, 0.0], "normal_ned": [1.0, 0.0, 0.0]},
                          subject="S01", trials=3, out=out, practice=False, say=said.append)
    assert [p.name for p in first] == [f"trial-00-practice-seed{PRACTICE_SEED}"] + [
        f"trial-0{k + 1}-seed{s}" for k, s in enumerate(TRIAL_SEEDS[:3])]
    assert len(second) == 3 and any("is not a whole number" in line for line in said)
    return out


def test_each_trial_has_its_files_and_replays_to_the_same_metrics(trials: Path, tmp_path: Path):
    trial = trials / "S01" / "canyon" / f"trial-01-seed{TRIAL_SEEDS[0]}"
    for name in ("trial.json", "scenario.toml", "replay.toml", "inputs.jsonl", "ticks.jsonl", "metrics.json",
                 "events.jsonl", "tlx.json"):
        assert (trial / name).is_file(), name
    info = json.loads((trial / "trial.json").read_text())
    assert info["subject"] == "S01" and info["seed"] == TRIAL_SEEDS[0] and not info["practice"]
    metrics = json.loads((trial / "metrics.json").read_text())
    assert metrics["seed"] == TRIAL_SEEDS[0] and metrics["n_agents"] == 8 and metrics["traversed"] is True
    ticks = (trial / "ticks.jsonl").read_text().splitlines()
    assert len(ticks) == metrics["steps"] + 1 and "p_group" in json.loads(ticks[-1])
    kinds = [json.loads(line)["kind"] for line in (trial / "events.jsonl").read_text().splitlines()]
    assert kinds == ["trial_start", "trial_end"]
    tlx = json.loads((trial / "tlx.json").read_text())
    assert tuple(tlx) == TLX_KEYS and all(0 <= v <= 100 for v in tlx.values())
    # operator.kind = replay on the recorded inputs flies the same run: the same metrics
    again = execute(trial / "replay.toml", backend="kinematic", out_dir=tmp_path / "replay", overrides={},
                    plots=False, quiet=True)
    differ = {k for k in metrics if metrics[k] != again.get(k)}
    assert differ <= {"scenario", "scenario_file", "operator", "wall_time_s"}, differ
    assert again["operator"] == "replay"


def test_report_writes_a_row_per_trial_a_summary_with_the_baseline_and_a_figure(trials: Path, tmp_path: Path):
    result = write_report([trials], tmp_path / "report", say=lambda line: None)
    with (tmp_path / "report" / "trials.csv").open() as f:
        rows = list(csv.DictReader(f))
    ours = [r for r in rows if r["subject"] == "S01"]
    assert len(ours) == 7 and {r["operator"] for r in ours} == {"canyon", "hold"}
    base = [r for r in rows if r["subject"] == "baseline"]
    assert sorted(int(r["seed"]) for r in base) == sorted(TRIAL_SEEDS[:3])  # the practice seed is not a baseline
    canyon = [r for r in ours if r["operator"] == "canyon" and r["practice"] == "False"]
    assert all(r["traversed"] == "True" and float(r["traverse_time_s"]) > 0 for r in canyon)
    assert all(0 < float(r["duty_cycle"]) <= 1 and float(r["hand_path_m"]) > 0 for r in canyon)
    assert all(r["tlx_mental"] == "55" and float(r["tlx_raw"]) == pytest.approx((55 + 20 + 70 + 30 + 60 + 40) / 6)
               for r in canyon)
    hold = [r for r in ours if r["operator"] == "hold"]
    assert all(float(r["duty_cycle"]) == 1.0 for r in hold) and all(r["tlx_raw"] == "" for r in hold)
    summary = {(s["subject"], s["operator"]): s for s in result["summary"]}
    assert summary[("S01", "canyon")]["trials"] == 3 and summary[("S01", "canyon")]["success_rate"] == 1.0
    assert summary[("baseline", baseline_kind())]["baseline"] is True  # shepherd since issue 18
    assert result["figure"] is not None and result["figure"].stat().st_size > 10_000


def test_tlx_scales_and_refusals():
    answers = iter(["101", "-1", "x"])
    with pytest.raises(TlxError, match="tlx.mental"):
        ask_tlx(lambda q: next(answers), say=lambda s: None)
    assert ask_tlx(lambda q: "0", say=lambda s: None) == dict.fromkeys(TLX_KEYS, 0)


def test_metrics_from_a_console_tick_log_see_a_traversal(small_canyon: Path):
    from scenarios.config import load_scenario

    sc = load_scenario(small_canyon)
    wall = sc.environment.walls[0]
    east = (wall.gap_east_min_m + wall.gap_east_max_m) / 2
    ticks = []
    for k in range(300):  # 4 vehicles flying north through the gap's middle at 3 m/s
        n = -10.0 + 0.3 * k
        pos = [[n + dn, east + de, -10.0] for dn, de in ((0, 0), (1, 1), (-1, 1), (1, -1))]
        ticks.append({"t_s": 0.1 * k, "sysid": [1, 2, 3, 4], "pos_ned": pos, "vel_ned": [[3.0, 0, 0]] * 4,
                      "member": [True] * 4, "u_ned": [[0.0, 0, 0]] * 4, "tuning": {"alpha": 0.0}, "pair": None})
    m = metrics_from_ticklog(sc, ticks)
    assert m["n_agents"] == 4 and m["traversed"] is True and m["agents_breached_wall"] == 0
    assert m["traverse_time_s"] == pytest.approx((wall.north_max_m + 10.0 + 1.0) / 3.0, abs=1.0)
    with pytest.raises(ValueError, match="no vehicles"):
        metrics_from_ticklog(sc, [])


@pytest.mark.parametrize("argv, says", [
    (["run", "canyon", "--operator", "wizard", "--subject", "S1", "--trials", "1"], "--operator"),
    (["run", "canyon", "--operator", "canyon", "--subject", "../x", "--trials", "1"], "--subject"),
    (["run", "canyon", "--operator", "canyon", "--subject", "S1", "--trials", "0"], "--trials"),
    (["run", "nowhere_scenario", "--operator", "canyon", "--subject", "S1", "--trials", "1"], "nowhere_scenario"),
    (["run", "canyon", "--operator", "replay", "--subject", "S1", "--trials", "1"], "FILE"),
    (["report", "/nonexistent-trials"], "no trials"),
])
def test_bad_input_is_one_line_and_exit_2(argv, says, tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    parser = argparse.ArgumentParser()
    trial_cli.add_arguments(parser)
    assert trial_cli.run(parser.parse_args([*argv, "--out", str(tmp_path / "o")])) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("swarmgcs trial:") and says in err[0], err


def test_a_trial_is_never_overwritten(trials: Path, small_canyon: Path):
    with pytest.raises(TrialError, match="exists"):
        run_protocol(small_canyon, operator={"kind": "canyon"}, subject="S01", trials=1, out=trials, practice=False,
                     say=lambda s: None)
    assert not list((trials / "S01" / "canyon").glob(".*"))  # nothing half-written left behind
    np.testing.assert_equal(len(list((trials / "S01" / "canyon").iterdir())), 4)


def test_a_persons_trial_waits_for_them_and_keeps_the_consoles_log(small_canyon: Path, tmp_path: Path):
    """A console kind: the subject is asked before each run, and the console's operator log sits
    between the trial's start and end (a stand-in for the console writes what its kinematic backend
    does: the recording, the replay's timeseries and metrics, the operator log)."""
    from scenarios.run import execute

    asked: list[str] = []

    def fly(scenario_file: Path, kind: str, run_dir: Path) -> int:
        assert kind == "keyboard" and asked, "the console starts only after the subject said so"
        execute(scenario_file, backend="kinematic", out_dir=run_dir / "replay", overrides={"operator.kind": "none"},
                plots=False, quiet=True, record_path=run_dir / "inputs.jsonl")
        (run_dir / "replay" / "metrics.json").replace(run_dir / "metrics.json")
        (run_dir / "operator.jsonl").write_text('{"kind": "hand", "verb": "toggle", "hand": "right"}\n', encoding="utf-8")
        return 0

    [trial] = run_protocol(small_canyon, operator={"kind": "keyboard"}, subject="P1", trials=1, out=tmp_path,
                           practice=False, ask=lambda q: asked.append(q) or "", say=lambda s: None, fly=fly)
    assert len(asked) == 1 and "press Enter" in asked[0]
    kinds = [json.loads(line)["kind"] for line in (trial / "events.jsonl").read_text().splitlines()]
    assert kinds == ["trial_start", "hand", "trial_end"]
    assert json.loads((trial / "metrics.json").read_text())["backend"] == "console-kinematic"


def test_a_scripted_kind_flies_the_scenarios_own_table_for_it(small_canyon: Path, tmp_path: Path):
    """``--operator canyon`` on a scenario whose operator is a tuned canyon flies that canyon, as the
    baseline of the report does (they were two operators under one name)."""
    from scenarios.config import load_scenario

    tuned = tmp_path / "tuned.toml"
    tuned.write_text(f'extends = "{small_canyon}"\n[operator]\nkind = "canyon"\nstart_s = 4.0\nlead_m = 7.0\n',
                     encoding="utf-8")
    [trial] = run_protocol(tuned, operator={"kind": "canyon"}, subject="S9", trials=1, out=tmp_path / "t",
                           practice=False, say=lambda s: None)
    op = load_scenario(trial / "scenario.toml").operator
    assert op["kind"] == "canyon" and op["start_s"] == 4.0 and op["lead_m"] == 7.0
