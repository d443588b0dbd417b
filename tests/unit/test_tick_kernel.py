"""gcs.loop: the fused tick (``compute_tick_fused``, one compiled call) equals the unfused one
(``compute_tick`` and the gcs.swarm metric functions, the oracle) on random fleets: members and
non-members, unknown positions and velocities, bad headings, with and without an operator (one
or two hands, a limit on the influence), noise, walls and a fence, report ages and loss, and
more agents than the all-pairs kernel takes (the cell list); and the runner's per-vehicle
selection (``select_rows``) equals the numpy expressions it replaces."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs import swarm
from gcs.loop._tick_kernel import select_rows
from gcs.loop.tick import TickInput, compute_tick, compute_tick_fused
from gcs.safety import SafetyConfig
from gcs.types import ControllerPair, ControllerPose, CouzinParams, DampingOn, Environment, Tuning, Wall, idle_pose
from px4_contract import FlightMode

ENVIRONMENTS = [
    Environment(),
    Environment(ground=True, min_separation_m=0.5),
    Environment(ground=True, ceiling_d_m=-12.0, geofence_min_ned=(-15.0, -15.0, -30.0),
                geofence_max_ned=(15.0, 15.0, 0.0), min_separation_m=1.0),
    Environment(ground=True, min_separation_m=0.5, walls=(Wall(north_m=5.0, gap_east_min_m=-3.0, gap_east_max_m=3.0),)),
]
PARAMS = [CouzinParams(), CouzinParams(tau_s=0.05, speed_m_s=2.0, noise_sd_rad=0.0),
          CouzinParams(fov_deg=360.0, normalise_desired=False, include_self_in_orientation=False,
                       noise_order="after_turn")]
TUNINGS = [Tuning(0.5, 0.2, 0.1), Tuning(0.0), Tuning(2.0, np.diag([1.0, 0.5, 0.2]), 0.3, u_max=0.4),
           Tuning(5.0, 1.0, 0.5, stroke_m=3.0, stroke_speed_m_s=3.0),  # the shipped bounded spring
           Tuning(5.0, 1.0, 0.5, stroke_m=0.1, stroke_speed_m_s=0.2, damping_on=DampingOn.CENTROID),
           Tuning(20.0, 1.0, 0.0, stroke_m=1.0, gate_repulsion=True)]
TOL = {"rtol": 1e-11, "atol": 1e-11}


def _pose(rng: np.random.Generator, engaged: bool) -> ControllerPose:
    return ControllerPose(rng.uniform(-20, 20, 3), rng.normal(size=3) + 1e-3, rng.uniform(-1, 1, 3), True, engaged,
                          0.0, float(rng.uniform(0.2, 1.0)))


@st.composite
def tick_cases(draw: st.DrawFn) -> tuple[TickInput, np.ndarray, int]:
    n = draw(st.sampled_from([1, 2, 5, 16, 40, 230]))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    spread = draw(st.sampled_from([2.0, 8.0, 30.0]))
    pos = rng.uniform(-spread, spread, (n, 3)) + np.array([0.0, 0.0, -8.0])
    vel = rng.uniform(-3.0, 3.0, (n, 3))
    present = rng.random(n) > draw(st.sampled_from([0.0, 0.2]))
    pos[~present] = np.nan
    vel[rng.random(n) < 0.1] = np.nan
    members = rng.random(n) > draw(st.sampled_from([0.0, 0.3, 0.95]))
    if draw(st.booleans()):
        members |= ~present  # members without a position: the law drops them, the metrics count them
    heading = rng.normal(size=(n, 3))
    heading[rng.random(n) < 0.1] = draw(st.sampled_from([0.0, math.nan]))
    yaw = rng.uniform(-4.0, 4.0, n)
    yaw[rng.random(n) < 0.1] = math.nan
    pair = draw(st.sampled_from(["none", "one", "two", "idle"]))
    pair_v = None if pair == "none" else ControllerPair(
        _pose(rng, True) if pair in ("one", "two") else idle_pose(), _pose(rng, pair == "two"))
    age = rng.uniform(0.0, 1.5, n) if draw(st.booleans()) else None
    loss = rng.uniform(0.0, 0.5, n) if draw(st.booleans()) else None
    inp = TickInput(pos, vel, present, members, heading, yaw, pair_v, draw(st.sampled_from(TUNINGS)),
                    draw(st.sampled_from(PARAMS)), draw(st.sampled_from(ENVIRONMENTS)),
                    draw(st.sampled_from([SafetyConfig(), SafetyConfig(iterations=1, lag_s=0.0)])), 0.0,
                    dt_s=0.05, report_age_s=age, loss=loss)
    return inp, members, seed


@settings(max_examples=150, deadline=None)
@given(tick_cases())
def test_fused_tick_equals_compute_tick_and_metrics(case: tuple[TickInput, np.ndarray, int]) -> None:
    inp, members, seed = case
    ref = compute_tick(inp, np.random.default_rng(seed))
    rng = np.random.default_rng(seed)
    out, metrics = compute_tick_fused(inp, rng, members)
    # with no hand pulling, the fused call runs exactly the unfused operations: equal to the bit
    exact = inp.pair is None or all(hand.active_weight == 0.0 for hand in inp.pair)
    for name in ("heading_ned", "u_ned", "desired_ned", "alpha_u_ned", "steered_ned", "vel_cmd_ned", "vel_sp_ned",
                 "yaw_sp_rad"):
        # the yaw's wrap is a float modulo, which numba and numpy round differently in the last
        # bit now and then (found by this test: 1 ulp at N = 230): equal within TOL, not to the bit
        if exact and name != "yaw_sp_rad":
            assert np.array_equal(getattr(out, name), getattr(ref, name), equal_nan=True), name
        np.testing.assert_allclose(getattr(out, name), getattr(ref, name), err_msg=name, **TOL)
    np.testing.assert_allclose(out.autonomy_share, ref.autonomy_share, **TOL)
    # the science figures: which bound binds, the zones each member saw, who a solid repels,
    # and the turn's agreement with the operator-free turn
    for name in ("bound", "zone_counts", "wall_repelled"):
        a, b = getattr(out, name), getattr(ref, name)
        assert (a is None) == (b is None), name
        if a is not None:
            assert np.array_equal(a, b), name
    if out.turn_cos is not None or ref.turn_cos is not None:
        np.testing.assert_allclose(out.turn_cos, ref.turn_cos, err_msg="turn_cos", rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(out.safety.vel_ned, ref.safety.vel_ned, **TOL)
    for name in ("fence_limited", "separation_limited", "speed_limited", "outside_fence"):
        assert np.array_equal(getattr(out.safety, name), getattr(ref.safety, name)), name
    np.testing.assert_allclose(out.safety.min_pair_distance_m, ref.safety.min_pair_distance_m, **TOL)
    # the same draws from the generator: the next one agrees
    ref_rng = np.random.default_rng(seed)
    compute_tick(inp, ref_rng)
    assert rng.random() == ref_rng.random()
    # the snapshot's metrics as the loop computed them unfused
    pos_m = np.nan_to_num(inp.pos_ned)
    p_ref = float(swarm.polarisation(ref.heading_ned, members)) if members.any() else math.nan
    m_ref = float(swarm.milling(pos_m, ref.heading_ned, members)) if members.sum() > 1 else math.nan
    nn = swarm.nearest_neighbour_distances(pos_m, inp.present) if inp.present.sum() > 1 else np.zeros(0)
    np.testing.assert_allclose(metrics.polarisation, p_ref, **TOL)
    np.testing.assert_allclose(metrics.milling, m_ref, **TOL)
    assert metrics.min_separation_m == (float(nn.min()) if nn.size else math.inf)


def test_fused_tick_bit_identical_without_an_operator() -> None:
    # without influence nothing is written differently from the unfused kernels: equal to the bit
    rng = np.random.default_rng(3)
    n = 16
    pos = rng.uniform(-6, 6, (n, 3)) + [0, 0, -8]
    inp = TickInput(pos, rng.normal(size=(n, 3)), np.ones(n, bool), np.ones(n, bool), rng.normal(size=(n, 3)),
                    rng.uniform(-3, 3, n), None, Tuning(0.5), CouzinParams(), Environment(ground=True), SafetyConfig(),
                    0.0, report_age_s=np.full(n, 0.02), loss=np.zeros(n))
    ref = compute_tick(inp, np.random.default_rng(1))
    out, _ = compute_tick_fused(inp, np.random.default_rng(1), inp.members)
    for name in ("heading_ned", "vel_sp_ned", "yaw_sp_rad"):
        assert np.array_equal(getattr(out, name), getattr(ref, name)), name
    assert not np.array_equal(out.heading_ned, inp.heading_ned)  # it did step


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0, 1, 16, 254]), st.booleans())
def test_select_rows_equals_the_numpy_selection(seed: int, n: int, with_telemetry_ok: bool) -> None:
    rng = np.random.default_rng(seed)
    rows = np.sort(rng.choice(256, n, replace=False)).astype(np.intp)
    out_t, in_set_t, heading_known_t, yaw_known_t = (rng.random(256) < 0.5 for _ in range(4))
    heading_t, yaw_t = rng.normal(size=(256, 3)), rng.normal(size=256)
    link_ok, aligned, duplicate, telemetry_ok, streaming = (rng.random(n) < 0.8 for _ in range(5))
    custom_mode = rng.choice([int(FlightMode.OFFBOARD), int(FlightMode.POSCTL)], n).astype(np.int64)
    pos, att = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    pos[rng.random(n) < 0.1, rng.integers(0, 3)] = np.nan
    att[rng.random(n) < 0.1, 2] = np.nan
    outs = [np.empty(n, dtype=bool) for _ in range(5)] + [np.empty((n, 3)), np.empty(n)]
    joining = select_rows(rows, out_t, in_set_t, heading_t, heading_known_t, yaw_t, yaw_known_t, link_ok, aligned,
                          duplicate, telemetry_ok, with_telemetry_ok, custom_mode, int(FlightMode.OFFBOARD), streaming,
                          pos, att, *outs)
    out_now = out_t[rows]
    in_set = in_set_t[rows] & ~out_now
    healthy = link_ok & aligned & ~duplicate & (telemetry_ok if with_telemetry_ok else True)
    eligible = healthy & (custom_mode == int(FlightMode.OFFBOARD)) & streaming
    want = [out_now, in_set, eligible, in_set & eligible, aligned & np.isfinite(pos).all(axis=1) & ~duplicate,
            heading_t[rows], np.where(yaw_known_t[rows], yaw_t[rows], att[:, 2])]
    for k, (got, exp) in enumerate(zip(outs, want, strict=True)):
        assert np.array_equal(got, exp, equal_nan=True), k
    assert joining == int((~heading_known_t[rows]).sum())
