"""canyon_milling (issue 12, Fig. 5b as flown): a short kinematic run, the trade-off sweep on a
scenario without a wall, and the new keys' bad input."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from scenarios.config import load_scenario
from scenarios.kinematic import run_kinematic
from scenarios.sweep import SweepError, load_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "canyon_milling.toml"


def test_short_canyon_milling_run_mills_then_is_nudged_within_its_limit() -> None:
    s = load_scenario(SCENARIO, {"run.duration_s": 45.0})
    assert s.tuning.alpha == 5.0 and s.tuning.u_max == 0.3 and s.has_walls
    m = run_kinematic(s).metrics
    # it settled into a mill before the operator's first nudge at 30 s
    assert m["settled_at_s"] is not None and m["settled_at_s"] < 30.0
    assert m["m_group_before"] > 0.4
    # each agent keeps at least 1 / (1 + u_max) of its own direction while nudged
    assert m["autonomy_share_during"] >= 1.0 / 1.3 - 1e-9
    assert 0.0 < m["influence_active_fraction"] < 0.5  # nudges from 30 s, half of the time
    assert m["traversed"] is False and m["agents_breached_wall"] == 0  # 45 s is too short to get there
    assert m["n_groups_max"] == 1


def test_uncapped_influence_takes_most_of_the_direction() -> None:
    """The contrast that makes the limit necessary: eq. 7 as printed at α = 5 takes most of
    every agent's direction on a mill (the plane's pull grows with the distance to it)."""
    m = run_kinematic(load_scenario(SCENARIO, {"run.duration_s": 40.0, "influence.u_max": 0.0})).metrics
    assert m["autonomy_share_during"] < 0.3


def test_tradeoff_sweep_without_a_wall_reports_traversed_as_empty(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scenario = "{ROOT / "scenarios" / "milling_guided.toml"}"\nplot = "tradeoff"\n'
                     '[fixed]\n"run.duration_s" = 45.0\n"vehicles.count" = 8\n'
                     '[grid]\n"influence.alpha" = [0.0, 5.0]\n"run.seed" = [1, 2]\n')
    plan = load_sweep(sweep)
    records = run_sweep(plan, tmp_path / "out", workers=1, log=lambda _: None)
    assert all(r["status"] == "ok" for r in records)
    with (tmp_path / "out" / "results.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert {r["traversed"] for r in table} == {""}
    with (tmp_path / "out" / "tradeoff.csv").open() as fh:
        agg = {float(r["influence.alpha"]): r for r in csv.DictReader(fh)}
    assert agg[0.0]["traverse_rate"] == "" and agg[5.0]["traverse_rate"] == ""
    assert agg[0.0]["autonomy_by_definition"] == "True" and float(agg[0.0]["autonomy_share_during_mean"]) == 1.0
    assert float(agg[5.0]["autonomy_share_during_mean"]) < 1.0
    assert (tmp_path / "out" / "sweep.png").stat().st_size > 5_000


def test_tradeoff_plot_needs_alpha_swept(tmp_path: Path) -> None:
    sweep = tmp_path / "bad.toml"
    sweep.write_text(f'scenario = "{SCENARIO}"\nplot = "tradeoff"\n[grid]\n"run.seed" = [1]\n')
    with pytest.raises(SweepError, match=r"bad.toml: plot: .*influence.alpha"):
        load_sweep(sweep)
    sweep.write_text(f'scenario = "{SCENARIO}"\nplot = "curve"\n[grid]\n"run.seed" = [1]\n')
    with pytest.raises(SweepError, match=r"bad.toml: plot: expected one of summary, tradeoff"):
        load_sweep(sweep)


@pytest.mark.parametrize("body,key", [
    ("[influence]\nu_max = -0.5\n", "influence.u_max"),
    ("[influence]\nu_max = 'big'\n", "influence.u_max"),
    ("[operator]\nkind = 'canyon'\nnudge_off_s = -1.0\n", "operator.nudge_off_s"),
    ("[operator]\nkind = 'canyon'\nnudge_on_s = 0.0\n", "operator.nudge_on_s"),
    ("[operator]\nkind = 'pulse'\ntimes_s = [1.0]\nfollow = 2.0\n", "operator.follow"),
])
def test_bad_new_keys_are_one_line_naming_file_and_key(tmp_path: Path, body: str, key: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(f'extends = "{SCENARIO}"\n{body}')
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "apps.cli", "run", str(path), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0] and str(path) in lines[0], lines
    assert not out.exists()
