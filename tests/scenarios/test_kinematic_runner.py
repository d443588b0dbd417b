"""The kinematic runner end to end: outputs, determinism, the metrics' meaning."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scenarios.run import execute
from scenarios.config import load_scenario, scenario_from_mapping
from scenarios.kinematic import run_kinematic, spawn_state
from gcs.loop.metrics import TIMESERIES_COLUMNS

ROOT = Path(__file__).resolve().parents[2]

REQUIRED_METRICS = {
    "scenario", "backend", "seed", "n_agents", "duration_s", "steps", "alpha", "p_group_mean", "m_group_mean",
    "p_group_final", "m_group_final", "n_groups_final", "min_separation_m", "safety_events", "traversed",
    "centroid_start_ned", "centroid_end_ned",
}


def short(**sections):
    base = {"run": {"duration_s": 10.0, "seed": 3}, "vehicles": {"count": 12}}
    for k, v in sections.items():
        base.setdefault(k, {}).update(v)
    return scenario_from_mapping(base)


def test_run_writes_every_required_output(tmp_path: Path) -> None:
    out = tmp_path / "run"
    metrics = execute(ROOT / "scenarios" / "canyon.toml", backend="kinematic", out_dir=out,
                      overrides={"run.duration_s": 8.0, "influence.alpha": 0.0}, quiet=True)
    on_disk = json.loads((out / "metrics.json").read_text())
    assert REQUIRED_METRICS <= set(on_disk)
    assert on_disk["p_group_mean"] == pytest.approx(metrics["p_group_mean"])
    assert on_disk["steps"] == 80 and on_disk["n_agents"] == 16 and on_disk["backend"] == "kinematic"
    assert on_disk["traversed"] is False  # 8 s is far too short to reach a wall 60 m away
    with (out / "timeseries.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == TIMESERIES_COLUMNS
    assert len(rows) == 1 + 81
    for name in ("order", "influence_centroid", "trajectories3d", "yaw"):
        for ext in ("png", "svg"):
            assert (out / f"{name}.{ext}").stat().st_size > 5_000, name
    traj = np.load(out / "trajectories.npz")
    assert traj["pos_ned"].shape == (81, 16, 3)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no staging left over


def test_same_seed_same_run_other_seed_other_run() -> None:
    a = run_kinematic(short()).metrics
    b = run_kinematic(short()).metrics
    c = run_kinematic(short(run={"seed": 4})).metrics
    assert a == b
    assert a["centroid_end_ned"] != c["centroid_end_ned"]


def test_alpha_zero_with_an_operator_is_the_autonomous_swarm() -> None:
    pulses = {"kind": "pulse", "times_s": [2.0], "amplitudes_m": [8.0], "widths_s": [4.0], "axis": "east"}
    plain = run_kinematic(short())
    with_operator = run_kinematic(short(operator=pulses, influence={"alpha": 0.0}))
    np.testing.assert_array_equal(plain.final_state.pos_ned, with_operator.final_state.pos_ned)


def test_centroid_moves_at_most_at_swarm_speed() -> None:
    result = run_kinematic(short(swarm={"speed": 2.0}))
    ts = result.recorder.timeseries()
    centre = ts[:, 3:6]
    step_m = np.linalg.norm(np.diff(centre, axis=0), axis=1)
    assert step_m.max() <= 2.0 * 0.1 + 1e-9
    assert result.metrics["steps"] == 100


def test_spawn_respects_radius_and_spacing() -> None:
    s = short(spawn={"radius_m": 4.0, "center_ned": [10.0, -5.0, -30.0]})
    state = spawn_state(s, np.random.default_rng(0))
    off = state.pos_ned - np.array([10.0, -5.0, -30.0])
    assert np.linalg.norm(off, axis=1).max() <= 4.0 + 1e-9
    d = np.linalg.norm(state.pos_ned[:, None] - state.pos_ned[None], axis=2) + np.eye(state.n) * 99
    assert d.min() >= 1.0 - 1e-9  # r_r apart where space allows


def test_spawn_heading_with_spread() -> None:
    s = short(spawn={"heading_ned": [0.0, 1.0, 0.0], "heading_spread_deg": 10.0})
    state = spawn_state(s, np.random.default_rng(0))
    assert (state.heading_ned[:, 1] > np.cos(np.radians(30))).all()


def test_failed_run_leaves_no_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import scenarios.kinematic as kin

    def explode(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(kin, "run_kinematic", explode)
    with pytest.raises(RuntimeError, match="^boom$"):
        execute(ROOT / "scenarios" / "milling.toml", backend="kinematic", out_dir=tmp_path / "r", overrides={}, quiet=True)
    assert list(tmp_path.iterdir()) == []


def test_cli_run_and_compare(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "apps.cli"]
    for name, alpha in (("a", 0), ("b", 1)):
        proc = subprocess.run([*cmd, "run", str(ROOT / "scenarios/milling.toml"), "--out", str(tmp_path / name),
                               "--set", "run.duration_s=3", "--set", f"influence.alpha={alpha}", "--no-plots", "--quiet"],
                              capture_output=True, text=True, timeout=240)
        assert proc.returncode == 0, proc.stderr
        assert "metrics.json" in proc.stdout
    proc = subprocess.run([*cmd, "compare", str(tmp_path / "a"), str(tmp_path / "b")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    alpha_line = next(line for line in proc.stdout.splitlines() if line.startswith("alpha "))
    assert alpha_line.rstrip().endswith("*")  # the differing row is marked
    proc = subprocess.run([*cmd, "plot", str(tmp_path / "a")], capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0 and "order.png" in proc.stdout


def test_record_then_replay_reproduces_the_run(tmp_path: Path) -> None:
    rec = tmp_path / "op.jsonl"
    guided = {"run.duration_s": 30.0}
    first = run_kinematic(load_scenario(ROOT / "scenarios" / "canyon.toml", guided), record_path=rec)
    assert rec.exists() and rec.stat().st_size > 1000
    replayed = run_kinematic(load_scenario(ROOT / "scenarios" / "canyon.toml",
                                           {**guided, "operator.kind": "replay", "operator.file": str(rec)}))
    np.testing.assert_array_equal(first.final_state.pos_ned, replayed.final_state.pos_ned)
    assert first.metrics["centroid_end_ned"] == replayed.metrics["centroid_end_ned"]


def test_unavailable_source_is_a_one_line_input_error(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "apps.cli", "run", str(ROOT / "scenarios/milling.toml"),
                           "--set", "operator.kind=replay", "--set", f"operator.file={tmp_path / 'none.jsonl'}",
                           "--out", str(tmp_path / "r"), "--quiet"], capture_output=True, text=True, timeout=240)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "none.jsonl" in lines[0] and "operator" in lines[0]
    assert not (tmp_path / "r").exists()
