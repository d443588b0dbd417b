"""canyon_milling (Fig. 5b as flown, issue 18): a short kinematic run, the trade-off sweep on a
scenario without a wall, and the keys' bad input."""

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


def test_the_shepherd_waits_for_the_mill_and_every_bound_is_reported() -> None:
    s = load_scenario(SCENARIO, {"run.duration_s": 60.0})
    assert s.tuning.alpha == 5.0 and s.tuning.u_max is None and s.has_walls and s.operator["kind"] == "shepherd"
    m = run_kinematic(s).metrics
    # it engaged only after the mill had formed (m_group >= 0.6 seen for 10 s)
    assert m["engaged_at_s"] is not None and m["settled_at_s"] is not None and m["engaged_at_s"] >= 10.0
    assert m["m_group_before"] >= 0.5
    assert 0.0 <= m["bound_bind_fraction"] <= 1.0 and m["wall_contact_agent_steps"] == 0
    assert m["influenced_agent_ticks"] > 0 and m["intrusion_median"] is not None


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
