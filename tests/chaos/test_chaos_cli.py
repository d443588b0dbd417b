"""``swarmgcs chaos``: bad arguments exit 2 with one line; the table has one row per outcome."""

from __future__ import annotations

import subprocess
import sys

import pytest

from apps.chaos import COLUMNS, table
from gcs.chaos.rig import FaultOutcome


@pytest.mark.parametrize("args, needle", [
    (["--faults", "loss_0,lost_99"], "--faults: unknown fault 'lost_99'"),
    (["--count", "1"], "--count"),
    (["--speed-factor", "0"], "--speed-factor"),
    (["--fly-s", "-3"], "--fly-s"),
    (["--seeds", "1,x"], "--seeds: expected comma-separated integers"),
])
def test_bad_arguments_exit_2_in_one_line(args: list[str], needle: str) -> None:
    r = subprocess.run([sys.executable, "-m", "apps.cli", "chaos", *args], capture_output=True, text=True,
                       timeout=120, check=False)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and needle in r.stderr, r.stderr
    assert not r.stdout  # nothing flew


def test_table_has_a_row_per_outcome_with_its_notes() -> None:
    a = FaultOutcome("loss_20", "point", 16, 4.0, flown_s=20.0, min_separation_m=0.61, ok=True,
                     extra={"measured_loss": 0.197})
    b = FaultOutcome("gcs_kill", "point", 16, 4.0, error="RuntimeError: arm: 15/16 ok")
    lines = table([a, b]).splitlines()
    assert len(lines) == 4 and lines[0].count("|") == len(COLUMNS) + 2
    assert "| loss_20 | point | 16 | 4.0 | 20.0 |" in lines[2] and "measured_loss=0.197" in lines[2]
    assert "ERROR RuntimeError: arm: 15/16 ok" in lines[3] and "| False |" in lines[3]
