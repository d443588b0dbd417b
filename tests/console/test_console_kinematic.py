"""The console's real UI on the kinematic backend (scenarios/live_kinematic.py): keyboard hands
steer the model, the push shows, ctrl+q ends the flight, and the recording replays to it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from console_fakes import wait_for

from gcs.console import make_console
from gcs.console.port_config import SourceTap
from gcs.console.screens import ConsoleScreen
from scenarios.config import load_scenario
from scenarios.kinematic import run_kinematic
from scenarios.live_kinematic import KinematicPort
from vr_input import make_source


def small(tmp_path: Path, duration: float) -> Path:
    """The shipped canyon with 8 agents, flown by the keyboard hands."""
    from scenarios.catalog import resolve_scenario

    path = tmp_path / "small.toml"
    path.write_text(f'extends = "{resolve_scenario("canyon")}"\n[vehicles]\ncount = 8\n[run]\nduration_s = {duration}\n'
                    '[operator]\nkind = "keyboard"\n', encoding="utf-8")
    return path


async def test_keyboard_hands_in_the_real_console_steer_the_model(tmp_path: Path):
    path = small(tmp_path, 120.0)  # longer than the test: it quits with ctrl+q
    sc = load_scenario(path)
    kb = make_source({"kind": "keyboard"}, environment=sc.environment, seed=sc.seed)
    tap = SourceTap(kb, "keyboard", record=tmp_path / "inputs.jsonl")
    # real time: the swarm reaches the wall (60 m ahead, where the model sheds a push into it) after
    # ~20 s, not 5 s; at 4x a loaded box that was slow to deliver the keys had it at the wall first
    port = KinematicPort(sc, tap, run_dir=tmp_path, speed_factor=1.0, scenario_file=path)
    port.start()
    app = make_console(port, oplog_path=tmp_path / "operator.jsonl")
    async with app.run_test(size=(160, 50)) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, ConsoleScreen) and port.latest() is not None,
                       timeout_s=60.0, what="the model's first tick")  # numba compiles on a loaded box
        # right hand (normal north), engaged, 8 m ahead: every agent behind the plane, all pulled north
        await pilot.press("v", "g", *["w"] * 16)
        await wait_for(pilot, lambda: tap.last_pair is not None and tap.last_pair.right.weight == 1.0,
                       what="the right hand engaged in the model")
        await wait_for(pilot, lambda: float(port.latest().push_ned[0]) > 0.05,
                       what="the model pushed north")
        await wait_for(pilot, lambda: "swarm pushed N" in str(app.screen.query_one("#influence").render()),
                       timeout_s=20.0, what="the influence panel saying so")
        await pilot.press("ctrl+q")
        await wait_for(pilot, lambda: port.closed, timeout_s=60.0, what="the port closed")
    header = json.loads((tmp_path / "inputs.jsonl").read_text().splitlines()[0])
    assert header["source"] == "keyboard"
    metrics = json.loads((tmp_path / "metrics.json").read_text())  # the flown part, replayed
    assert 0 < metrics["steps"] < 1200 and metrics["influence_active_fraction"] > 0
    replay = run_kinematic(load_scenario(tmp_path / "replay.toml"))
    assert np.array_equal(replay.final_state.pos_ned, port.trajectory[-1].pos_ned)
