"""The paper's two experiments on the kinematic backend, across seeds.

Canyon (Fig. 5): autonomous (α = 0) the swarm does not traverse the gap; with α = 5,
B = 0.5 I, K = I and the scripted canyon operator it does. Pulse (Fig. 4): pulses move the
centroid along the pulse axis in the pulse's direction; with α = 0 they do not.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scenarios.config import load_scenario
from scenarios.kinematic import run_kinematic

ROOT = Path(__file__).resolve().parents[2]
CANYON = ROOT / "scenarios" / "canyon.toml"
PULSE = ROOT / "scenarios" / "pulse.toml"


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_canyon_autonomous_fails_guided_traverses(seed: int) -> None:
    guided_scenario = load_scenario(CANYON, {"run.seed": seed})
    assert guided_scenario.tuning.alpha == 5.0 and guided_scenario.operator["kind"] == "canyon"
    autonomous = run_kinematic(load_scenario(CANYON, {"run.seed": seed, "influence.alpha": 0.0})).metrics
    guided = run_kinematic(guided_scenario).metrics
    assert autonomous["traversed"] is False
    assert autonomous["agents_passed_fraction"] < 0.9
    assert guided["traversed"] is True
    assert guided["agents_passed_fraction"] >= 0.9
    assert guided["traverse_time_s"] is not None and guided["traverse_time_s"] < guided["duration_s"]
    assert guided["agents_breached_wall"] == 0  # through the gap, never through the wall
    assert guided["n_groups_final"] == 1  # guided, not torn apart


def _pulse_displacements(alpha: float, seed: int) -> list[float]:
    scenario = load_scenario(PULSE, {"influence.alpha": alpha, "run.seed": seed, "run.duration_s": 90.0})
    ts = run_kinematic(scenario).recorder.timeseries()
    t, centroid_e = ts[:, 0], ts[:, 4]
    out = []
    for start, width in zip(scenario.operator["times_s"], [scenario.operator["widths_s"][0]] * 3):
        i0, i1 = np.searchsorted(t, start), np.searchsorted(t, start + width)
        out.append(float(centroid_e[i1] - centroid_e[i0]))
    return out


@pytest.mark.parametrize("seed", [1, 2])
def test_pulses_move_the_centroid_along_their_sign(seed: int) -> None:
    amplitudes = load_scenario(PULSE).operator["amplitudes_m"]
    guided = _pulse_displacements(5.0, seed)
    autonomous = _pulse_displacements(0.0, seed)
    # a nudge (|α·u_i| <= u_max), not a drive: most pulses move the centroid their way, about as
    # far as the plane was put ahead (the held plane's spring relaxes), and together clearly
    # more than the autonomous swarm drifts; one pulse may lose against the swarm's own motion
    assert sum(np.sign(m) == np.sign(a) for a, m in zip(amplitudes, guided)) >= len(amplitudes) - 1, guided
    signed = sum(np.sign(a) * m for a, m in zip(amplitudes, guided))
    assert signed > 2.0 * sum(abs(m) for m in autonomous), (guided, autonomous)
    assert max(abs(m) for m in guided) < 2.0 * max(abs(a) for a in amplitudes), guided


def test_literal_sign_pushes_the_other_way() -> None:
    scenario = load_scenario(PULSE, {"influence.sign": "literal", "run.duration_s": 30.0})
    ts = run_kinematic(scenario).recorder.timeseries()
    t, centroid_e = ts[:, 0], ts[:, 4]
    i0, i1 = np.searchsorted(t, 20.0), np.searchsorted(t, 28.0)
    assert centroid_e[i1] - centroid_e[i0] < -5.0  # a +east pulse drives the swarm west
