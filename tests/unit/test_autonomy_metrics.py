"""Autonomy and microscopic retention (issue 12 item 1): autonomy_share, local order, the KS
statistic of nearest-neighbour distances, phases with a settled "before", groups over the run."""

from __future__ import annotations

import numpy as np
import pytest

from gcs import swarm
from gcs.swarm.metrics import close_pair_count
from gcs.types import CouzinParams, Environment, SwarmState
from gcs.loop.metrics import (
    NEIGHBOUR_METRICS_EVERY_N,
    TIMESERIES_COLUMNS,
    MetricsRecorder,
    ks_statistic,
    neighbour_metrics_every_k,
    settle_index,
)

ENV = Environment()


def lattice(n_side=4, spacing=2.0):
    g = np.arange(n_side) * spacing
    pos = np.array([[x, y, -20.0] for x in g for y in g])
    return pos


# ------------------------------------------------------------------ autonomy_share


def test_autonomy_share_is_one_without_influence_and_falls_as_the_push_grows():
    d = np.tile([1.0, 0.0, 0.0], (5, 1))
    assert swarm.autonomy_share(d, None, None) == 1.0
    assert swarm.autonomy_share(d, np.zeros((5, 3)), None) == 1.0
    assert swarm.autonomy_share(d, np.tile([0.0, 1.0, 0.0], (5, 1)), None) == pytest.approx(0.5)
    assert swarm.autonomy_share(d, np.tile([0.0, 99.0, 0.0], (5, 1)), None) == pytest.approx(0.01)
    # only active agents count; d = alpha u = 0 is autonomous; nobody active is NaN
    au = np.zeros((5, 3))
    au[0] = [0.0, 3.0, 0.0]
    active = np.array([True, True, False, False, False])
    assert swarm.autonomy_share(d, au, active) == pytest.approx((0.25 + 1.0) / 2)
    assert swarm.autonomy_share(np.zeros((2, 3)), np.zeros((2, 3)), None) == 1.0
    assert np.isnan(swarm.autonomy_share(d, au, np.zeros(5, bool)))


def test_step_exposes_d_and_alpha_u_on_the_scale_it_adds_them():
    rng = np.random.default_rng(0)
    pos = lattice()
    state = SwarmState(pos, np.tile([1.0, 0.0, 0.0], (len(pos), 1)), np.ones(len(pos), bool))
    params = CouzinParams(noise_sd_rad=0.0)
    u = np.tile([0.0, 2.0, 0.0], (len(pos), 1))
    res = swarm.step(state, params, ENV, rng, u_ned=u, alpha=3.0)
    np.testing.assert_array_equal(res.alpha_u_ned, 3.0 * u)
    plain = swarm.step(state, params, ENV, np.random.default_rng(0))
    np.testing.assert_array_equal(plain.alpha_u_ned, 0.0)
    np.testing.assert_array_equal(res.desired_ned, plain.desired_ned)  # d_i is taken before the influence
    share = swarm.autonomy_share(res.desired_ned, res.alpha_u_ned, state.active)
    dn = np.linalg.norm(res.desired_ned, axis=1)
    assert share == pytest.approx(float(np.mean(dn / (dn + 6.0))))


# ------------------------------------------------------------------ local order, KS, settling


def test_local_order_aligned_lattice_is_one_and_alternating_rows_are_zero():
    pos = lattice(n_side=4, spacing=2.0)
    aligned = np.tile([1.0, 0.0, 0.0], (16, 1))
    np.testing.assert_allclose(swarm.local_order(pos, aligned, None, 2.5), 1.0)
    # neighbours within 2.1 m: only the 4 lattice neighbours; checkerboard headings +/-N
    sign = np.array([1.0 if (i // 4 + i % 4) % 2 == 0 else -1.0 for i in range(16)])
    lo = swarm.local_order(pos, aligned * sign[:, None], None, 2.1)
    # an interior agent: itself against 4 opposite neighbours -> |1 - 4| / 5
    interior = [5, 6, 9, 10]
    np.testing.assert_allclose(lo[interior], 3.0 / 5.0)
    # nobody within the radius: NaN; inactive agents are neither counted nor reported
    assert np.isnan(swarm.local_order(pos, aligned, None, 1.0)).all()
    active = np.zeros(16, bool)
    active[[0, 1]] = True
    np.testing.assert_allclose(swarm.local_order(pos, aligned * sign[:, None], active, 2.1), 0.0, atol=1e-12)


def test_local_order_matches_a_brute_force_count_at_scale():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 30, size=(3000, 3))
    head = rng.normal(size=(3000, 3))
    active = rng.random(3000) > 0.1
    got = swarm.local_order(pos, head, active, 2.0)
    idx = np.flatnonzero(active)
    p, h = pos[idx], head[idx] / np.linalg.norm(head[idx], axis=1, keepdims=True)
    for k in rng.choice(len(idx), 50, replace=False):
        near = np.linalg.norm(p - p[k], axis=1) < 2.0
        near[k] = False
        want = np.linalg.norm(h[near].sum(axis=0) + h[k]) / (1 + near.sum()) if near.any() else np.nan
        np.testing.assert_allclose(got[k], want, atol=1e-12)


def test_ks_statistic():
    a = np.array([1.0, 2.0, 3.0, 4.0])
    assert ks_statistic(a, a) == 0.0
    assert ks_statistic(a, a + 10.0) == 1.0
    assert ks_statistic(a, np.array([3.0, 4.0])) == pytest.approx(0.5)
    assert ks_statistic(np.array([1.0, np.inf]), np.array([1.0, 1.0])) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="two non-empty samples"):
        ks_statistic(a, np.zeros(0))


def test_settle_index_waits_for_a_calm_window_and_the_minimum_time():
    t = np.arange(300) * 0.1
    p = np.where(t < 12.0, np.sin(3 * t), 0.9)  # wild until 12 s, then flat
    m = np.full_like(t, 0.1)
    k = settle_index(t, p, m, min_s=9.0)
    assert k is not None and 16.9 <= t[k] <= 17.1  # 12 s + the 5 s window
    assert t[settle_index(t, m, m, min_s=9.0)] == pytest.approx(9.0)  # calm all along: the minimum
    assert settle_index(t, np.sin(3 * t), m, min_s=9.0) is None


def test_neighbour_metrics_every_k_grows_with_n():
    assert neighbour_metrics_every_k(16) == 1
    assert neighbour_metrics_every_k(NEIGHBOUR_METRICS_EVERY_N) == 1
    assert neighbour_metrics_every_k(10_000) == 10


# ------------------------------------------------------------------ the recorder, frozen and driven


def _record(rec, t, pos, head, influenced, share):
    rec.record(t, pos, head, np.ones(len(pos), bool), np.array([0.0, 1.0, 0.0]) if influenced else np.zeros(3),
               alpha=5.0, engaged=(influenced, False), autonomy_share=share)


def test_a_frozen_swarm_keeps_autonomy_one_and_ks_zero():
    """Positions and headings that never change: whatever the phase, nothing moved."""
    pos = lattice()
    head = np.tile([1.0, 0.0, 0.0], (16, 1))
    rec = MetricsRecorder(16, ENV, link_radius_m=3.0, local_radius_m=2.5, settle_min_s=1.0)
    for k in range(300):
        _record(rec, 0.1 * k, pos, head, 150 <= k < 200, 1.0)
    s = rec.summary(steps=299, duration_s=29.9)
    assert s["autonomy_share_during"] == 1.0
    assert s["nn_ks_during"] == 0.0 and s["nn_ks_after"] == 0.0
    assert s["settle_rule"] == "calm" and s["settled_at_s"] == pytest.approx(5.0)
    for label in ("before", "during", "after"):
        assert s[f"local_order_{label}"] == pytest.approx(1.0)
        assert s[f"p_group_{label}"] == pytest.approx(1.0)
    assert s["n_groups_max"] == 1 and s["n_groups_link_radius_m"] == 3.0
    assert s["influence_active_fraction"] == pytest.approx(50 / 300)


def test_a_swarm_spread_and_split_during_influence_is_seen():
    """During the influence the agents sit twice as far apart, in two groups: KS 1, two groups."""
    pos = lattice()
    head = np.tile([1.0, 0.0, 0.0], (16, 1))
    split = pos * 2.0
    split[8:] += [0.0, 100.0, 0.0]
    rec = MetricsRecorder(16, ENV, link_radius_m=3.0, local_radius_m=2.5, settle_min_s=1.0)
    for k in range(200):
        during = 100 <= k < 150
        _record(rec, 0.1 * k, split if during else pos, head, during, 0.05 if during else 1.0)
    s = rec.summary(steps=199, duration_s=19.9)
    assert s["nn_ks_during"] == 1.0 and s["nn_ks_after"] == 0.0
    assert s["autonomy_share_during"] == pytest.approx(0.05)
    assert s["n_groups_max"] == 16  # 4 m apart with a 3 m link: every agent alone
    assert s["local_order_during"] is None  # nobody within 2.5 m of anyone
    assert s["local_order_before"] == pytest.approx(1.0)


def test_influence_counts_only_with_alpha_and_a_hand():
    pos, head = lattice(), np.tile([1.0, 0.0, 0.0], (16, 1))
    rec = MetricsRecorder(16, ENV, link_radius_m=3.0)
    rec.record(0.0, pos, head, np.ones(16, bool), np.array([1.0, 0, 0]), alpha=0.0, engaged=(True, True))
    rec.record(0.1, pos, head, np.ones(16, bool), np.array([1.0, 0, 0]), alpha=5.0, engaged=(False, False))
    rec.record(0.2, pos, head, np.ones(16, bool), np.zeros(3), alpha=5.0, engaged=(False, True))
    col = rec.timeseries()[:, TIMESERIES_COLUMNS.index("influenced")]
    np.testing.assert_array_equal(col, [0, 0, 1])


def test_neighbour_metrics_skip_ticks_when_asked():
    pos, head = lattice(), np.tile([1.0, 0.0, 0.0], (16, 1))
    rec = MetricsRecorder(16, ENV, link_radius_m=3.0, neighbour_every_k=3)
    for k in range(7):
        rec.record(0.1 * k, pos, head, np.ones(16, bool), np.zeros(3), 0.0)
    ts = rec.timeseries()
    measured = np.isfinite(ts[:, TIMESERIES_COLUMNS.index("n_groups")])
    np.testing.assert_array_equal(measured, [True, False, False, True, False, False, True])
    assert rec.summary(steps=6, duration_s=0.6)["neighbour_metrics_every_k"] == 3


def test_the_loop_tick_reports_autonomy_share_as_the_model_applied_it():
    from gcs.loop.tick import TickInput, compute_tick
    from gcs.safety import SafetyConfig
    from gcs.types import ControllerPair, ControllerPose, Tuning, idle_pose

    pos = lattice()
    n = len(pos)
    ones = np.ones(n, bool)
    head = np.tile([1.0, 0.0, 0.0], (n, 1))
    # a plane 30 m east of the swarm, normal east: alpha u = 5 * 30 east, |d| = 1
    hand = ControllerPose(np.array([0.0, 30.0, -20.0]), np.array([0.0, 1.0, 0.0]), np.zeros(3), True, True, 0.0)
    tuning = Tuning(alpha=5.0, K=np.eye(3), B=0.5 * np.eye(3))

    def tick(pair):
        inp = TickInput(pos, np.zeros((n, 3)), ones, ones, head, np.zeros(n), pair, tuning, CouzinParams(), ENV,
                        SafetyConfig(), 0.0)
        return compute_tick(inp, np.random.default_rng(0))

    driven = tick(ControllerPair(hand, idle_pose()))
    assert driven.autonomy_share < 0.02
    np.testing.assert_allclose(driven.alpha_u_ned, 5.0 * driven.u_ned)
    assert tick(None).autonomy_share == 1.0
    assert tick(ControllerPair.idle()).autonomy_share == 1.0


def _brute_groups(p, r):
    n = len(p)
    parent = list(range(n))

    def find(a):
        while parent[a] != a:
            a = parent[a]
        return a
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    for i in range(n):
        for j in range(i + 1, n):
            if d[i, j] < r:
                parent[find(i)] = find(j)
    return len({find(i) for i in range(n)})


@pytest.mark.parametrize("scale", [0.3, 3.0, 40.0, 5000.0])  # 5000: spread out, the hash path
def test_neighbour_stats_and_close_pairs_match_brute_force(scale):
    rng = np.random.default_rng(int(scale * 10))
    n = 120
    pos = rng.normal(size=(n, 3)) * scale
    pos[1] = pos[0]  # coincident
    head = rng.normal(size=(n, 3))
    active = rng.random(n) > 0.15
    link, local = 2.5, 1.5
    st = swarm.neighbour_stats(pos, head, active, link, local)
    p = pos[active]
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    np.fill_diagonal(d, np.inf)
    nn = d.min(axis=1)
    np.testing.assert_allclose(st.nn_m, np.where(nn < link, nn, np.inf))
    assert st.n_groups == _brute_groups(p, link) == swarm.count_groups(pos, active, link)
    assert close_pair_count(pos, active, 0.7) == int((np.triu(d < 0.7, 1)).sum())
    h = head[active] / np.linalg.norm(head[active], axis=1, keepdims=True)
    near = d < local
    want = np.linalg.norm(near.astype(float) @ h + h, axis=1) / (1 + near.sum(axis=1))
    want[near.sum(axis=1) == 0] = np.nan
    np.testing.assert_allclose(st.local_order, want, atol=1e-12)
