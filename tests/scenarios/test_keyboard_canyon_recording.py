"""Fig. 5b flown by hand (issue 19, item 4): the shipped keyboard recording of canyon_milling
replays with ``operator.kind = "replay"`` on its seed to the same traversal, no agent in a wall.

The recording was flown through the console's real UI (``swarmgcs console --backend kinematic``
in tmux, the keys pressed by ``scripts/fly_canyon_keys.py`` reading the panels: docs/console.md,
"Fly the canyon"); the console's own end-of-flight replay wrote the metrics stored beside this
test. Numbers tied to code: a change to the recording, the model or the scenario fails here.
If the change is meant (the model moved on), fly it again and remake the figures with
``python -m tests.scenarios.test_keyboard_canyon_recording`` (and say why in the commit); a
model on which the recording no longer traverses cleanly fails the first assertions anyway.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from gcs.resources import data_path
from scenarios.catalog import resolve_scenario
from scenarios.config import load_scenario
from scenarios.kinematic import run_kinematic

SEED = 101
RECORDING = data_path("scenarios", "recordings") / f"canyon_milling_keyboard_seed{SEED}.jsonl"
KEYS = RECORDING.with_suffix(".keys.jsonl")
EXPECTED = Path(__file__).parent / "data" / f"canyon_milling_keyboard_seed{SEED}.json"
FIGURES = ("duration_s", "steps", "traversed", "traversed_at_s", "traverse_after_engage_s", "engaged_at_s",
           "wall_contact_agent_steps", "agents_breached_wall", "agents_passed_fraction", "largest_group_share",
           "n_groups_final", "m_group_before", "min_separation_m", "safety_events", "turn_agreement", "intrusion_median",
           "bound_bind_fraction", "influence_active_fraction", "autonomy_share_during", "goal_speed_m_s")


def replay_scenario(tmp_path: Path, seed: int = SEED, duration_s: float | None = None) -> Any:
    """canyon_milling with the recording as its operator, as the console's replay.toml has it."""
    base = resolve_scenario("canyon_milling")
    samples = len(RECORDING.read_text(encoding="utf-8").splitlines()) - 1  # one a step: the time flown
    flown_s = duration_s if duration_s is not None else round(samples * load_scenario(base).couzin.tau_s, 6)
    path = tmp_path / "replay.toml"
    path.write_text(f'extends = {json.dumps(str(base))}\n\n[run]\nseed = {seed}\nduration_s = {flown_s!r}\n\n'
                    f'[operator]\nkind = "replay"\nfile = {json.dumps(str(RECORDING))}\n', encoding="utf-8")
    return load_scenario(path)


def figures(tmp_path: Path, seed: int = SEED) -> dict[str, Any]:
    m = run_kinematic(replay_scenario(tmp_path, seed)).metrics
    return {k: m.get(k) for k in FIGURES}


def test_the_recording_says_what_was_flown_and_by_which_keys() -> None:
    header = json.loads(RECORDING.read_text(encoding="utf-8").splitlines()[0])
    assert {k: header[k] for k in ("scenario", "seed", "source")} == {"scenario": "canyon_milling", "seed": SEED,
                                                                      "source": "keyboard"}
    assert "scripts/fly_canyon_keys.py" in header["made"]  # a script pressed the keys, not a person
    keys = [json.loads(line) for line in KEYS.read_text(encoding="utf-8").splitlines()]
    hand = [k for k in keys if k["kind"] == "hand"]
    assert hand[0]["verb"] == "toggle" and hand[0]["hand"] == "both"  # b: both hands engaged
    assert {k["verb"] for k in hand} == {"toggle", "move", "select"} and len(hand) > 20
    assert keys[-1]["kind"] == "quit"


def test_the_keyboard_recording_replays_to_the_same_traversal(tmp_path: Path) -> None:
    stored = json.loads(EXPECTED.read_text(encoding="utf-8"))
    now = figures(tmp_path)
    assert now["traversed"] is True and now["wall_contact_agent_steps"] == 0 and now["agents_breached_wall"] == 0
    assert now["largest_group_share"] == 1.0  # one swarm through the gap
    assert now.keys() == stored.keys()
    for k, v in stored.items():
        assert now[k] == (pytest.approx(v, rel=1e-9, abs=1e-12) if isinstance(v, float) else v), k


def test_the_same_keys_on_another_seed_fly_another_flight(tmp_path: Path) -> None:
    """The comparison can fail: the hands of seed 101 on seed 102's swarm are another run."""
    stored = json.loads(EXPECTED.read_text(encoding="utf-8"))
    other = figures(tmp_path, seed=SEED + 1)
    assert (other["traversed_at_s"], other["min_separation_m"]) != (stored["traversed_at_s"], stored["min_separation_m"])


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        EXPECTED.write_text(json.dumps(figures(Path(tmp)), indent=1, sort_keys=True) + "\n", encoding="utf-8")
    print(f"wrote {EXPECTED}")
