"""The console's kinematic backend flies the very swarm ``swarmgcs run`` flies: the session's
recording, replayed on the same seed, gives the same trajectory to the bit and the same metrics;
what the backend cannot do is refused (the console's real UI on it: tests/console/
test_console_kinematic.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gcs.console.port_api import PortStatus
from gcs.console.port_config import SourceTap
from scenarios.config import load_scenario
from scenarios.kinematic import run_kinematic
from scenarios.live_kinematic import KinematicPort
from vr_input import make_source

SMALL = """extends = "{base}"
[vehicles]
count = 8
[run]
duration_s = {duration}
[operator]
kind = "canyon"
"""


def small(tmp_path: Path, duration: float) -> Path:
    from scenarios.catalog import resolve_scenario

    path = tmp_path / "small.toml"
    path.write_text(SMALL.format(base=resolve_scenario("canyon"), duration=duration), encoding="utf-8")
    return path


def test_the_flight_and_its_replay_are_the_same_to_the_bit(tmp_path: Path):
    path = small(tmp_path, 12.0)
    sc = load_scenario(path)
    tap = SourceTap(make_source(sc.operator, environment=sc.environment, seed=sc.seed), "canyon",
                    record=tmp_path / "inputs.jsonl")
    port = KinematicPort(sc, tap, run_dir=tmp_path, speed_factor=1e6, scenario_file=path)
    port.start()
    port._thread.join(60.0)
    assert port.closed and port.status == PortStatus.CLOSED
    snap = port.latest()
    assert snap.fleet.n == 8 and snap.members.all() and np.linalg.norm(snap.push_ned) > 0  # the canyon operator pushes
    # the replay (what metrics.json is) flies the same swarm: final positions equal to the bit
    replay = load_scenario(tmp_path / "replay.toml")
    again = run_kinematic(replay)
    assert np.array_equal(again.final_state.pos_ned, port.trajectory[-1].pos_ned)
    assert np.array_equal(again.final_state.heading_ned, port.trajectory[-1].heading_ned)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["operator"] == "replay" and metrics["steps"] == 120 and port.metrics == metrics
    # the backend refuses what it cannot do, in one line
    port.set_tuning(sc.tuning.with_(alpha=1.0))
    assert any(e.kind == "refused" for e in port.drain_events())
    import asyncio

    with pytest.raises(RuntimeError, match="no vehicles"):
        asyncio.run(port.act("arm_all"))
