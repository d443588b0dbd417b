"""gcs.safety: the compiled layer (``apply_safety``) equals the numpy one law by law
(``apply_safety_reference``, the oracle), on crowded swarms with walls, a fence, unknown
positions, uncommanded vehicles, report ages and loss."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.safety import SafetyConfig, apply_safety, apply_safety_reference
from gcs.types import Environment, Wall

ENVIRONMENTS = [
    Environment(),
    Environment(ground=True, min_separation_m=0.5),
    Environment(ground=True, ceiling_d_m=-12.0, geofence_min_ned=(-15.0, -15.0, -30.0),
                geofence_max_ned=(15.0, 15.0, 0.0), min_separation_m=1.0),
    Environment(ground=True, min_separation_m=0.5, walls=(Wall(north_m=5.0, gap_east_min_m=-3.0, gap_east_max_m=3.0),
                                                           Wall(north_m=-8.0, gap_east_min_m=0.0, gap_east_max_m=1.0))),
]


@st.composite
def layer_inputs(draw: st.DrawFn) -> dict[str, object]:
    n = draw(st.integers(0, 24))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    spread = draw(st.sampled_from([1.0, 4.0, 20.0]))  # crowded to sparse
    pos = rng.uniform(-spread, spread, (n, 3)) + np.array([0.0, 0.0, -5.0])
    if n >= 2 and draw(st.booleans()):
        pos[1] = pos[0]  # a coincident pair
    vel = rng.uniform(-6.0, 6.0, (n, 3))
    present = rng.random(n) > draw(st.sampled_from([0.0, 0.2]))
    pos[~present] = np.where(rng.random(((~present).sum(), 1)) < 0.5, np.nan, pos[~present])
    commanded = present & (rng.random(n) > draw(st.sampled_from([0.0, 0.3])))
    kw: dict[str, object] = {"commanded": commanded, "present": present}
    if draw(st.booleans()):
        meas = rng.uniform(-3.0, 3.0, (n, 3))
        meas[rng.random(n) < 0.1] = np.nan
        kw["vel_meas_ned"] = meas
        if draw(st.booleans()):
            age = rng.uniform(0.0, 2.0, n)
            age[rng.random(n) < 0.1] = draw(st.sampled_from([math.nan, math.inf, -1.0]))
            kw["report_age_s"] = age
        if draw(st.booleans()):
            loss = rng.uniform(0.0, 0.9, n)
            loss[rng.random(n) < 0.1] = draw(st.sampled_from([math.nan, 1.0, -0.5]))
            kw["loss"] = loss
    env = draw(st.sampled_from(ENVIRONMENTS))
    cfg = draw(st.sampled_from([SafetyConfig(), SafetyConfig(iterations=1, lag_s=0.0, separation_guard_m=2.0),
                                SafetyConfig(iterations=6, max_speed_h_m_s=3.0, max_speed_v_m_s=1.0,
                                             wall_margin_m=2.0)]))
    return {"pos": pos, "vel": vel, "env": env, "cfg": cfg, "kw": kw}


def _assert_equal_layers(case: dict[str, object]) -> None:
    args = (case["pos"], case["vel"], case["env"], case["cfg"])
    got = apply_safety(*args, **case["kw"])  # type: ignore[arg-type]
    want = apply_safety_reference(*args, **case["kw"])  # type: ignore[arg-type]
    np.testing.assert_allclose(got.vel_ned, want.vel_ned, rtol=1e-9, atol=1e-9)
    for name in ("fence_limited", "separation_limited", "speed_limited", "outside_fence"):
        assert np.array_equal(getattr(got, name), getattr(want, name)), name
    assert math.isclose(got.min_pair_distance_m, want.min_pair_distance_m, rel_tol=1e-9, abs_tol=1e-9)
    assert not got.vel_ned.flags.writeable


@settings(max_examples=300, deadline=None)
@given(layer_inputs())
def test_compiled_layer_equals_the_numpy_reference(case: dict[str, object]) -> None:
    _assert_equal_layers(case)


def test_compiled_layer_equals_the_reference_without_optional_inputs() -> None:
    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 30):
        pos = rng.uniform(-3.0, 3.0, (n, 3))
        vel = rng.uniform(-5.0, 5.0, (n, 3))
        for env in ENVIRONMENTS:
            _assert_equal_layers({"pos": pos, "vel": vel, "env": env, "cfg": SafetyConfig(), "kw": {}})


def test_read_only_inputs_are_accepted() -> None:
    pos = np.array([[0.0, 0.0, -5.0], [0.6, 0.0, -5.0]])
    vel = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    for a in (pos, vel):
        a.setflags(write=False)
    res = apply_safety(pos, vel, Environment(min_separation_m=0.5))
    assert res.separation_limited.all() and res.vel_ned[0, 0] < 0 < res.vel_ned[1, 0]
