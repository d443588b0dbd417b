"""A recorded operator replays to the run that recorded it: the same swarm, the same metrics.

Both sides are flown on the code under test, never against figures frozen on an older model:
a scripted run is recorded and replayed here, and the shipped recording is replayed beside the
scripted run that made it (``REGENERATE``). When the swarm model or the scripted operator
changes, the shipped file no longer matches its run and the second test says how to remake it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gcs.resources import data_path
from scenarios.config import load_scenario
from scenarios.kinematic import run_kinematic

SHIPPED = data_path("scenarios", "recordings") / "canyon_operator_seed1.jsonl"
SHIPPED_RUN = {"run.duration_s": 35.0}  # on scenarios/canyon.toml (seed 1, alpha 5, the canyon operator)
REGENERATE = ("swarmgcs run canyon --set run.duration_s=35 --no-plots --out runs/recording "
              "--record scenarios/recordings/canyon_operator_seed1.jsonl")
NOT_COMPARED = {"operator"}  # the operator's kind: canyon for the run, replay for its replay


def flown(metrics: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in metrics.items() if k not in NOT_COMPARED}


def as_replay(overrides: dict[str, Any], recording: Path) -> dict[str, Any]:
    return {**overrides, "operator.kind": "replay", "operator.file": str(recording)}


def test_a_recorded_scripted_run_replays_to_the_same_swarm(tmp_path: Path) -> None:
    overrides = {"run.duration_s": 15.0, "run.seed": 3}
    recording = tmp_path / "canyon.jsonl"
    scripted = run_kinematic(load_scenario("canyon", overrides), record_path=recording)
    replayed = run_kinematic(load_scenario("canyon", as_replay(overrides, recording)))
    assert scripted.metrics["influence_active_fraction"] > 0.2  # there was an operator to record
    assert flown(replayed.metrics) == flown(scripted.metrics)
    np.testing.assert_array_equal(replayed.recorder.trajectories()["pos_ned"],
                                  scripted.recorder.trajectories()["pos_ned"])
    # and a recording of another run does not: the comparison can fail
    other = run_kinematic(load_scenario("canyon", {**as_replay(overrides, recording), "run.seed": 4}))
    assert flown(other.metrics) != flown(scripted.metrics)


def same_up_to_platform(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Equal, floats to CROSS_PLATFORM_REL. The shipped file holds the hand poses a scripted
    operator computed from the swarm on the box that recorded it; on a CPU where numpy takes other
    SIMD paths (AVX-512 against AVX2) the swarm differs in the last bits, and the poses with it
    (seen: 1e-14 relative in the 35-s run's metrics). A change of the model or the operator moves
    them by orders of magnitude more. Bit-identity on one box is the test above."""
    if a.keys() != b.keys():
        return False
    for k, v in a.items():
        w = b[k]
        if isinstance(v, float) and isinstance(w, float):
            if not (v == w or abs(v - w) <= CROSS_PLATFORM_REL * max(abs(v), abs(w)) + 1e-12):
                return False
        elif isinstance(v, dict) and isinstance(w, dict):
            if not same_up_to_platform(v, w):
                return False
        elif isinstance(v, list | tuple) and isinstance(w, list | tuple):
            if len(v) != len(w) or not all(same_up_to_platform({"x": x}, {"x": y}) for x, y in zip(v, w, strict=True)):
                return False
        elif v != w:
            return False
    return True


CROSS_PLATFORM_REL = 1e-6


def test_the_shipped_recording_replays_to_the_run_that_made_it() -> None:
    made = run_kinematic(load_scenario("canyon", SHIPPED_RUN))
    replayed = run_kinematic(load_scenario("canyon", as_replay(SHIPPED_RUN, SHIPPED)))
    # and the comparison can fail: a run on another seed is not the same up to the platform
    other = run_kinematic(load_scenario("canyon", {**as_replay(SHIPPED_RUN, SHIPPED), "run.seed": 2}))
    assert not same_up_to_platform(flown(other.metrics), flown(made.metrics))
    assert same_up_to_platform(flown(replayed.metrics), flown(made.metrics)), (
        f"{SHIPPED.name} no longer replays to the scripted run that made it (the model or the canyon "
        f"operator changed since it was recorded): remake it with `{REGENERATE}`")
