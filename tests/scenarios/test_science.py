"""Issue 18's experiments, reduced for make test (swarmgcs reproduce runs them in full): the wall
trials, Fig. 5b against its α = 0 control, Fig. 7's push, all on simulated time (kinematic),
each run judged against the α = 0 twin of the same seed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from scenarios.experiments import (
    FIG5B_CONTROLS, WALL_GEOMETRIES, WALL_LAWS, canyon_point, fig7_overrides, fig7_point, plain_point,
)

DATA = Path(__file__).resolve().parent / "data"
SEEDS = (1, 2)


@pytest.mark.parametrize("geometry", sorted(WALL_GEOMETRIES))
@pytest.mark.parametrize("law", ["linear", "stroke"])
def test_a_mill_pulled_at_a_wall_never_enters_it(geometry: str, law: str) -> None:
    for seed in SEEDS:
        m = plain_point("walls", {**WALL_GEOMETRIES[geometry], **WALL_LAWS[law], "influence.alpha": 20.0,
                                  "run.duration_s": 60.0, "run.seed": seed})
        assert m["wall_contact_agent_steps"] == 0, (geometry, law, seed)
        assert m["influence_active_fraction"] > 0.5  # the pull was on most of the run
        assert m["centroid_end_ned"][0] > 25.0 - 1.0 - 10.0  # and the swarm at the wall (its near face: 24 m)


def test_the_wall_trials_would_see_a_contact() -> None:
    """The counter the trials read is live: a swarm spawned across the wall's solid part
    counts agent-steps inside it (so the check above can fail)."""
    m = plain_point("walls", {**WALL_LAWS["linear"], "influence.alpha": 20.0, "run.duration_s": 5.0, "run.seed": 1,
                              "spawn.center_ned": [25.0, 0.0, -25.0]})
    assert m["wall_contact_agent_steps"] > 0


@pytest.mark.parametrize("seed", SEEDS)
def test_fig5b_reduced_the_shepherd_flies_the_mill_through_and_alpha0_does_not(seed: int) -> None:
    guided = canyon_point("canyon_milling", {"run.duration_s": 240.0, "run.seed": seed})
    scenario, over = FIG5B_CONTROLS["alpha0"]
    control = canyon_point(scenario, {**over, "run.duration_s": 240.0, "run.seed": seed})
    assert guided["engaged_at_s"] is not None and guided["m_group_before"] >= 0.5  # it waited for the mill
    assert guided["traversed"] is True and guided["wall_contact_agent_steps"] == 0
    assert control["traversed"] is False and control["wall_contact_agent_steps"] == 0
    # the retention figures are measured against the twin, and the verdict is theirs
    for key in ("nn_ks_during", "nn_ks_null_q95", "nn_median_ratio", "local_order_change", "close_per_agent_min_twin"):
        assert guided[key] is not None, key
    assert 0.0 <= guided["nn_ks_during"] <= 1.0 and len(guided["retention_met"]) == 4
    assert guided["bound_bind_fraction"] is not None and 0.0 <= guided["turn_agreement"] <= 1.0


@pytest.mark.parametrize("seed", SEEDS)
def test_fig7_reduced_a_strong_push_turns_the_average_yaw_toward_its_target(seed: int) -> None:
    east = fig7_point("milling_guided", {**fig7_overrides(2.5, "east"), "run.seed": seed})
    west = fig7_point("milling_guided", {**fig7_overrides(2.5, "west"), "run.seed": seed})
    assert abs(east["yaw_circular_mean_deg"] - 90.0) <= 30.0 and east["yaw_resultant"] >= 0.25
    assert abs(west["yaw_circular_mean_deg"] + 90.0) <= 30.0 and west["yaw_resultant"] >= 0.25
    assert east["yaw_arithmetic_mean_deg"] >= 30.0 and west["yaw_arithmetic_mean_deg"] <= -30.0
    # the autonomous twin's average yaw hovers round zero (Fig. 7's reference)
    assert abs(east["auto_arithmetic_mean_deg"]) <= 15.0 and east["auto_resultant"] <= 0.3


REGRESSION = DATA / "canyon_milling_seed1.json"
PLATFORM_KEY = "_platform"
# Across platforms the same code does not give the same bits: numpy picks its SIMD paths for the
# transcendental functions at run time (AVX-512 and AVX2 boxes differ in the last bit of tanh,
# exp, sin ...), and the milling dynamics amplify a last-bit difference to ~1e-3 of turn agreement
# in 90 s (seen: figures stored on an AVX-512 box, run on an AVX2 AMD EPYC). So the stored run is
# compared to the bit where it was made, and across platforms the discrete outcomes exactly and
# the continuous figures to CROSS_PLATFORM_REL -- still far inside what a change of the model moves.
CROSS_PLATFORM_REL = 0.02
DISCRETE_KEYS = ("engaged_at_s", "traversed_at_s", "wall_contact_agent_steps", "largest_group_share")
REGRESSION_KEYS = ("engaged_at_s", "traversed_at_s", "wall_contact_agent_steps", "largest_group_share", "bound_bind_fraction",
                   "turn_agreement", "intrusion_median", "m_group_before", "nn_ks_during", "nn_median_ratio", "goal_speed_m_s")


def platform_print() -> dict:
    """What decides the last bits of a run besides the code: the numeric libraries' versions and
    the SIMD features numpy dispatches to on this CPU."""
    import platform

    import llvmlite
    import numba
    import numpy as np
    umath = np._core._multiarray_umath
    simd = sorted(k for k, on in umath.__cpu_features__.items() if on and k in umath.__cpu_dispatch__)
    return {"machine": platform.machine(), "numpy": np.__version__, "numba": numba.__version__,
            "llvmlite": llvmlite.__version__, "numpy_simd": simd}


def regression_figures() -> dict:
    m = canyon_point("canyon_milling", {"run.duration_s": 90.0, "run.seed": 1})
    return {k: m.get(k) for k in REGRESSION_KEYS}


def test_canyon_milling_seed1_is_the_stored_run() -> None:
    """Numbers tied to code: seed 1 (90 s) equals the stored figures. After a change that is
    meant to move them: python -m tests.scenarios.test_science, and say why in the commit."""
    stored = json.loads(REGRESSION.read_text())
    made_on = stored.pop(PLATFORM_KEY)
    same_platform = made_on == platform_print()
    now = regression_figures()
    assert now.keys() == stored.keys()
    for k, v in stored.items():
        if not isinstance(v, float) or k in DISCRETE_KEYS:
            assert now[k] == v, k
        elif same_platform:
            assert now[k] == pytest.approx(v, rel=1e-12, abs=1e-15), k
        else:
            assert now[k] == pytest.approx(v, rel=CROSS_PLATFORM_REL, abs=1e-9), (k, made_on, platform_print())


if __name__ == "__main__":
    REGRESSION.write_text(json.dumps({**regression_figures(), PLATFORM_KEY: platform_print()}, indent=1,
                                     sort_keys=True) + "\n")
    print(f"wrote {REGRESSION}")
