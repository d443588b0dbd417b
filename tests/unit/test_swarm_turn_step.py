"""Turning (rate limit, noise), the step's composition, influence pass-through, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.swarm import couzin_directions, step, turn_toward
from gcs.types import CouzinParams, Environment, SwarmState

N, E, D = np.eye(3)
finite3 = arrays(np.float64, (5, 3), elements=st.floats(-10, 10))


def angle(a, b):
    with np.errstate(invalid="ignore", divide="ignore"):  # zero rows give nan, never compared
        a = a / np.linalg.norm(a, axis=-1, keepdims=True)
        b = b / np.linalg.norm(b, axis=-1, keepdims=True)
        return np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1))


@settings(max_examples=100, deadline=None)
@given(h=finite3, d=finite3, max_turn=st.floats(0.01, 3.0))
def test_turn_is_limited_unit_and_in_the_plane_of_heading_and_desired(h, d, max_turn):
    h = h + np.where(np.linalg.norm(h, axis=1, keepdims=True) < 1e-3, 1.0, 0.0)  # non-zero headings
    out = turn_toward(h, d, max_turn, 0.0, None)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    assert (angle(h, out) <= max_turn + 1e-9).all()
    ok = np.linalg.norm(d, axis=1) > 1e-6
    reach = ok & (angle(h, d) <= max_turn - 1e-9)
    np.testing.assert_allclose(out[reach], d[reach] / np.linalg.norm(d[reach], axis=1, keepdims=True), atol=1e-9)
    far = ok & (angle(h, d) > max_turn + 1e-6) & (angle(h, d) < math.pi - 1e-3)
    np.testing.assert_allclose(angle(h[far], out[far]), max_turn, atol=1e-9)
    normal = np.cross(h[far], d[far])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    np.testing.assert_allclose(np.sum(normal * out[far], axis=1), 0.0, atol=1e-9)
    none = np.linalg.norm(d, axis=1) == 0.0  # no desired direction: keep the heading
    np.testing.assert_allclose(out[none], h[none] / np.linalg.norm(h[none], axis=1, keepdims=True), atol=1e-12)


def test_turn_toward_a_desired_direction_straight_behind_still_turns_by_the_limit():
    out = turn_toward(np.array([N, D]), np.array([-N, -D]), 0.3, 0.0, None)
    np.testing.assert_allclose(angle(np.array([N, D]), out), 0.3, atol=1e-12)


def test_noise_deflects_by_a_gaussian_angle_in_a_uniform_direction():
    rng = np.random.default_rng(7)
    n, sd = 20000, 0.05
    h = np.tile(unit := np.array([0.3, -0.4, 0.866]) / np.linalg.norm([0.3, -0.4, 0.866]), (n, 1))
    out = turn_toward(h, h, 0.1, sd, rng, noise_order="after_turn")
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    a = angle(h, out)
    assert abs(a.mean() - sd * math.sqrt(2 / math.pi)) < 0.002  # mean of |N(0, sd)|
    assert abs(math.sqrt((a**2).mean()) - sd) < 0.002
    perp = out - np.outer(out @ unit, unit)
    assert np.linalg.norm(perp.mean(axis=0)) < 0.002  # no preferred deflection direction


def test_noise_draws_one_block_and_none_without_noise():
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    turn_toward(np.tile(N, (4, 1)), np.tile(E, (4, 1)), 0.1, 0.05, rng_a)
    rng_b.standard_normal((4, 3))
    assert rng_a.random() == rng_b.random()
    rng_c = np.random.default_rng(3)
    turn_toward(np.tile(N, (4, 1)), np.tile(E, (4, 1)), 0.1, 0.0, rng_c)
    assert rng_c.random() == np.random.default_rng(3).random()


def swarm(n=30, seed=0, spread=4.0):
    rng = np.random.default_rng(seed)
    return SwarmState(rng.normal(size=(n, 3)) * spread, rng.normal(size=(n, 3)), np.ones(n, bool))


def rollout(state, params, steps, seed, **kw):
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        state = step(state, params, Environment(), rng, **kw).state
    return state


def test_same_seed_same_rollout_bit_for_bit():
    p = CouzinParams()
    a, b = rollout(swarm(), p, 60, 5), rollout(swarm(), p, 60, 5)
    assert np.array_equal(a.pos_ned, b.pos_ned) and np.array_equal(a.heading_ned, b.heading_ned)
    c = rollout(swarm(), p, 60, 6)
    assert not np.array_equal(a.pos_ned, c.pos_ned)


def test_zero_alpha_or_no_u_is_bit_identical_to_no_influence_and_alpha_acts():
    p = CouzinParams()
    u = np.tile([0.0, 5.0, 0.0], (30, 1))
    plain = rollout(swarm(), p, 40, 1)
    assert np.array_equal(rollout(swarm(), p, 40, 1, u_ned=u, alpha=0.0).pos_ned, plain.pos_ned)
    assert np.array_equal(rollout(swarm(), p, 40, 1, u_ned=None, alpha=5.0).pos_ned, plain.pos_ned)
    pushed = rollout(swarm(), p, 40, 1, u_ned=u, alpha=1.0)
    drift = (pushed.pos_ned - plain.pos_ned).mean(axis=0)
    assert drift[1] > 5.0  # the group went east


def test_step_moves_at_constant_speed_and_reports_its_directions():
    p = CouzinParams(speed_m_s=2.0, tau_s=0.1)
    s0 = swarm()
    r = step(s0, p, Environment(), np.random.default_rng(0))
    np.testing.assert_allclose(np.linalg.norm(r.state.pos_ned - s0.pos_ned, axis=1), 0.2, atol=1e-12)
    np.testing.assert_allclose(r.state.pos_ned - s0.pos_ned, 0.2 * r.state.heading_ned, atol=1e-12)
    assert r.state.t_s == pytest.approx(0.1)
    np.testing.assert_array_equal(r.desired_ned, couzin_directions(s0.pos_ned, s0.heading_ned, s0.active, p))
    np.testing.assert_allclose(r.steered_ned, r.desired_ned, rtol=0, atol=1e-15)  # free space, no influence: d itself, normalised
    assert (angle(s0.heading_ned, r.state.heading_ned) <= p.max_turn_rad + 4 * p.noise_sd_rad).all()


def test_inactive_agents_stay_put_and_are_ignored():
    s0 = swarm(10)
    active = np.ones(10, bool)
    active[3] = False
    s0 = SwarmState(s0.pos_ned, s0.heading_ned, active)
    r = step(s0, CouzinParams(), Environment(), np.random.default_rng(0))
    np.testing.assert_array_equal(r.state.pos_ned[3], s0.pos_ned[3])
    np.testing.assert_array_equal(r.state.heading_ned[3], s0.heading_ned[3])
    assert not np.array_equal(r.state.pos_ned[4], s0.pos_ned[4])


def test_wrong_u_shape_is_rejected():
    with pytest.raises(ValueError, match="u_ned"):
        step(swarm(5), CouzinParams(), Environment(), np.random.default_rng(0), u_ned=np.zeros((4, 3)), alpha=1.0)


@settings(max_examples=200, deadline=None)
@given(h=finite3, d=finite3, max_turn=st.floats(0.01, 1.0), sd=st.floats(0.0, 2.0), seed=st.integers(0, 2**32 - 1))
def test_noise_before_the_turn_never_turns_a_step_more_than_the_limit(h, d, max_turn, sd, seed):
    """Couzin 2002's order: the desired direction is deflected, then the turn is limited."""
    h = h + np.where(np.linalg.norm(h, axis=1, keepdims=True) < 1e-3, 1.0, 0.0)
    out = turn_toward(h, d, max_turn, sd, np.random.default_rng(seed), noise_order="before_turn")
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    assert (angle(h, out) <= max_turn + 1e-9).all()


def test_noise_after_the_turn_overshoots_the_limit_and_before_does_not():
    """Agents at the turn limit (desired 90 deg away): after the turn, the noise adds to it."""
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    n, mt, sd = 20000, 0.07, 0.05
    h, d = np.tile(N, (n, 1)), np.tile(E, (n, 1))
    after = angle(h, turn_toward(h, d, mt, sd, rng_a, noise_order="after_turn"))
    before = angle(h, turn_toward(h, d, mt, sd, rng_b, noise_order="before_turn"))
    assert (after > mt + 1e-9).mean() > 0.4
    assert before.max() <= mt + 1e-9
    np.testing.assert_allclose(before, mt, atol=1e-9)  # a 90 deg +- noise target is still out of reach
    with pytest.raises(ValueError, match="noise_order"):
        turn_toward(h, d, mt, sd, rng_a, noise_order="sideways")
    with pytest.raises(ValueError, match="noise_order"):
        CouzinParams(noise_order="sideways")


def test_noise_before_the_turn_on_a_desired_direction_within_reach_is_the_gaussian():
    rng = np.random.default_rng(7)
    n, sd = 20000, 0.05
    h = np.tile(N, (n, 1))
    a = angle(h, turn_toward(h, h, 1.0, sd, rng))  # limit far above the noise: nothing clipped
    assert abs(math.sqrt((a**2).mean()) - sd) < 0.002


def test_step_uses_the_noise_order_of_its_params():
    s0 = swarm()
    for order in ("before_turn", "after_turn"):
        p = CouzinParams(noise_sd_rad=0.2, noise_order=order)
        r = step(s0, p, Environment(), np.random.default_rng(0))
        turned = angle(s0.heading_ned, r.state.heading_ned)
        assert (turned <= p.max_turn_rad + 1e-9).all() == (order == "before_turn")


@pytest.mark.parametrize("order", ["before_turn", "after_turn"])
def test_the_numpy_reference_turns_as_the_kernel_does(order):
    from gcs.swarm.reference import turn_numpy

    rng = np.random.default_rng(4)
    h, d = rng.normal(size=(500, 3)), rng.normal(size=(500, 3))
    p = CouzinParams(noise_sd_rad=0.3, noise_order=order)
    ours = turn_toward(h, d, p.max_turn_rad, p.noise_sd_rad, np.random.default_rng(9), noise_order=order)
    ref = turn_numpy(h, d, p, np.random.default_rng(9))
    np.testing.assert_allclose(ours, ref, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 60), seed=st.integers(0, 2**32 - 1), sd=st.sampled_from([0.0, 0.3]))
def test_step_state_is_what_the_checked_constructor_makes_bit_for_bit(n, seed, sd):
    # step builds its state unchecked: its pos and normalised headings must be exactly those of
    # pos + speed*tau*heading' and SwarmState(...), the numpy way
    rng = np.random.default_rng(seed)
    state = SwarmState(rng.normal(size=(n, 3)) * 3, rng.normal(size=(n, 3)), rng.random(n) < 0.8)
    params = CouzinParams(noise_sd_rad=sd)
    r = step(state, params, Environment(), np.random.default_rng(seed))
    turned = turn_toward(state.heading_ned, r.steered_ned, params.max_turn_rad, sd, np.random.default_rng(seed),
                         state.active, params.noise_order)
    want = SwarmState(state.pos_ned + (params.speed_m_s * params.tau_s) * turned * state.active[:, None], turned,
                      state.active, state.t_s + params.tau_s)
    for name in ("pos_ned", "heading_ned", "active"):
        got = getattr(r.state, name)
        assert np.array_equal(got, getattr(want, name)) and not got.flags.writeable
    assert r.state.t_s == want.t_s


@settings(max_examples=40, deadline=None)
@given(n=st.integers(0, 400), scale=st.sampled_from([0.3, 3.0, 30.0, 3000.0]),  # 3000: the hash path
       sep=st.sampled_from([0.0, 0.5, 2.0, 16.9, 40.0]), seed=st.integers(0, 2**32 - 1))
def test_the_step_counts_the_close_pairs_of_the_state_it_starts_from(n, scale, sep, seed):
    from gcs.swarm import safety_events

    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, 3)) * scale
    if n > 3:
        pos[1] = pos[0]  # coincident: a close pair though no direction
    state = SwarmState(pos, rng.normal(size=(n, 3)), rng.random(n) < 0.85)
    params, env = CouzinParams(), Environment(min_separation_m=sep)  # r_a = 17 m
    r = step(state, params, env, rng)
    if sep > params.r_a:  # beyond what the neighbour scan sees
        assert r.close_pairs_before is None
    else:
        assert r.close_pairs_before == safety_events(state.pos_ned, state.active, env)[1]
