"""Couzin zones (seed eqs. 1-4, Couzin et al. 2002): hand-computed cases, the blind cone,
inactive agents, and the two neighbour searches agreeing bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.swarm import couzin_directions
from gcs.swarm.reference import couzin_directions_numpy
from gcs.types import CouzinParams

N, E, D = np.eye(3)
P = CouzinParams(r_r=1.0, dr_o=2.0, dr_a=14.0)  # r_o = 3, r_a = 17
METHODS = ("allpairs", "celllist")


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def directions(pos, head, active=None, params=P, method="allpairs"):
    return couzin_directions(np.array(pos, float), np.array(head, float), active, params, method)


@pytest.mark.parametrize("method", METHODS)
def test_repulsion_points_away_and_the_one_repelled_from_behind_does_not_see_it(method):
    d = directions([[0, 0, 0], [0.5, 0, 0]], [N, N], method=method)
    np.testing.assert_allclose(d[0], -N, atol=1e-9)  # neighbour ahead inside r_r: move away
    np.testing.assert_allclose(d[1], N, atol=1e-9)  # agent 0 is right behind agent 1: blind


@pytest.mark.parametrize("method", METHODS)
def test_repulsion_weights_each_neighbour_once_whatever_its_distance(method):
    # x_ij normalised once: a neighbour at 0.3 m pushes as hard as one at 0.9 m
    d = directions([[0, 0, 0], [0.3, 0, 0], [0, 0.9, 0]], [N, N, N], method=method)
    np.testing.assert_allclose(d[0], unit([-1, -1, 0]), atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_repulsion_overrides_orientation_and_attraction(method):
    pos = [[0, 0, 0], [0, 0.8, 0], [0, -2, 0], [10, 0, 0]]
    head = [N, N, E, N]
    d = directions(pos, head, method=method)
    np.testing.assert_allclose(d[0], -E, atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_orientation_alone_includes_own_heading_by_default(method):
    pos = [[0, 0, 0], [0, 2, 0]]  # 2 m: orientation zone (1, 3)
    head = [N, E]
    np.testing.assert_allclose(directions(pos, head, method=method)[0], unit([1, 1, 0]), atol=1e-9)
    no_self = CouzinParams(r_r=1.0, dr_o=2.0, dr_a=14.0, include_self_in_orientation=False)
    np.testing.assert_allclose(directions(pos, head, params=no_self, method=method)[0], E, atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_attraction_alone_points_to_the_neighbour(method):
    d = directions([[0, 0, 0], [0, 10, 0]], [N, N], method=method)
    np.testing.assert_allclose(d[0], E, atol=1e-9)
    np.testing.assert_allclose(d[1], -E, atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_orientation_and_attraction_average_their_normalised_terms(method):
    pos = [[0, 0, 0], [0, 2, 0], [0, -10, 0], [0, -10.5, 0.5]]
    head = [N, E, N, N]
    d_o = unit(N + E)  # own heading + neighbour 1's
    d_a = unit(unit([0, -10, 0]) + unit([0, -10.5, 0.5]))
    expected = unit(0.5 * (d_o + d_a))
    np.testing.assert_allclose(directions(pos, head, method=method)[0], expected, atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_nothing_seen_keeps_the_heading(method):
    head = unit([1, 2, 3])
    d = directions([[0, 0, 0], [100, 0, 0]], [head, N], method=method)  # 100 m: out of range
    np.testing.assert_allclose(d[0], head, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_blind_cone_edge_at_half_the_field_of_perception(method):
    def seen(angle_deg):
        a = math.radians(angle_deg)
        pos = [[0, 0, 0], [10 * math.cos(a), 10 * math.sin(a), 0]]
        d = directions(pos, [N, N], method=method)
        return not np.allclose(d[0], N)

    assert seen(10) and seen(90) and seen(134)  # fov 270: half-angle 135
    assert not seen(136) and not seen(180) and not seen(-150)
    full = CouzinParams(fov_deg=360.0)
    d = directions([[0, 0, 0], [-10, 0, 0]], [N, N], params=full, method=method)
    np.testing.assert_allclose(d[0], -N, atol=1e-9)  # 360 deg: no blind cone


@pytest.mark.parametrize("method", METHODS)
def test_inactive_agents_are_neither_seen_nor_updated(method):
    pos = [[0, 0, 0], [0.5, 0, 0], [0, 10, 0]]
    head = [N, [0, 3, 4], N]
    d = directions(pos, head, active=np.array([True, False, True]), method=method)
    np.testing.assert_allclose(d[0], E, atol=1e-9)  # only the attractor at 10 m east counts
    np.testing.assert_allclose(d[1], [0, 0.6, 0.8], atol=1e-12)  # its own unit heading


def test_unknown_method_is_rejected():
    with pytest.raises(ValueError, match="method"):
        directions([[0, 0, 0]], [N], method="kdtree")


@pytest.mark.parametrize("seed", range(6))
def test_kernels_match_the_plain_numpy_reference(seed):
    rng = np.random.default_rng(seed)
    n = 80
    pos = rng.normal(size=(n, 3)) * (2.0 + 3.0 * seed)
    head = rng.normal(size=(n, 3))
    active = rng.random(n) < 0.9
    params = CouzinParams(dr_o=float(seed), dr_a=3.0 + 2.0 * seed, fov_deg=[270.0, 360.0, 200.0][seed % 3],
                          include_self_in_orientation=bool(seed % 2), normalise_desired=seed % 3 != 1)
    ref = couzin_directions_numpy(pos, head, active, params)
    for method in METHODS:
        np.testing.assert_allclose(couzin_directions(pos, head, active, params, method), ref, atol=1e-8)


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(0, 70),
    scale=st.sampled_from([0.5, 3.0, 20.0, 5000.0]),  # 5000: spread out, the hash path
    r_r=st.floats(0.2, 3.0),
    dr_o=st.floats(0.0, 6.0),
    dr_a=st.floats(0.0, 10.0),
    fov=st.sampled_from([90.0, 270.0, 359.0, 360.0]),
    include_self=st.booleans(),
    normalise=st.booleans(),
    seed=st.integers(0, 2**32 - 1),
)
def test_allpairs_and_celllist_are_bit_identical(n, scale, r_r, dr_o, dr_a, fov, include_self, normalise, seed):
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, 3)) * scale
    if n > 3:
        pos[1] = pos[0]  # coincident agents
        pos[2] = pos[0] + [r_r, 0, 0]  # exactly on a zone boundary
    head = rng.normal(size=(n, 3))
    active = rng.random(n) < 0.85
    params = CouzinParams(r_r=r_r, dr_o=dr_o, dr_a=dr_a, fov_deg=fov, include_self_in_orientation=include_self,
                          normalise_desired=normalise)
    a = couzin_directions(pos, head, active, params, "allpairs")
    b = couzin_directions(pos, head, active, params, "celllist")
    assert np.array_equal(a, b)
    if normalise:
        assert np.allclose(np.linalg.norm(a, axis=1), 1.0) if n else a.shape == (0, 3)


def test_auto_switches_search_at_the_threshold_without_changing_the_result():
    from gcs.swarm import ALLPAIRS_MAX_N

    rng = np.random.default_rng(11)
    for n in (ALLPAIRS_MAX_N, ALLPAIRS_MAX_N + 1, 3 * ALLPAIRS_MAX_N):
        pos = rng.normal(size=(n, 3)) * 6
        head = rng.normal(size=(n, 3))
        auto = couzin_directions(pos, head, None, P)
        assert np.array_equal(auto, couzin_directions(pos, head, None, P, "allpairs"))
        assert np.array_equal(auto, couzin_directions(pos, head, None, P, "celllist"))


def test_unnormalised_desired_is_the_seeds_raw_sums():
    """normalise_desired=False: d_r = -sum x_ij, d_o = sum v_j, 0.5 (d_o + d_a): lengths grow
    with the neighbours; the same directions as the normalised model in the one-zone cases."""
    raw = CouzinParams(r_r=1.0, dr_o=2.0, dr_a=10.0, fov_deg=360.0, normalise_desired=False)
    unit = CouzinParams(r_r=1.0, dr_o=2.0, dr_a=10.0, fov_deg=360.0)
    # agent 0 with three repulsion neighbours straight north, all at 0.5 m: d_r = -3 N
    pos = [[0, 0, 0], [0.5, 0, 0], [0.5, 0, 1e-9], [0.5, 1e-9, 0]]
    head = [N, E, E, E]
    for method in METHODS:
        d = couzin_directions(np.array(pos, float), np.array(head, float), None, raw, method)
        np.testing.assert_allclose(d[0], [-3.0, 0, 0], atol=1e-6)
    # orientation only (two neighbours 2 m east heading east) with the own heading (north)
    pos = [[0, 0, 0], [0, 2.0, 0], [0, 2.0, 0.5]]
    head = [N, E, E]
    d = couzin_directions(np.array(pos, float), np.array(head, float), None, raw)
    np.testing.assert_allclose(d[0], [1.0, 2.0, 0.0], atol=1e-9)
    du = couzin_directions(np.array(pos, float), np.array(head, float), None, unit)
    np.testing.assert_allclose(du[0], np.array([1.0, 2.0, 0.0]) / np.sqrt(5), atol=1e-9)
    # orientation (one at 2 m east, heading east) and attraction (one at 8 m north): 0.5 (d_o + d_a)
    pos = [[0, 0, 0], [0, 2.0, 0], [8.0, 0, 0]]
    head = [N, E, D]
    d = couzin_directions(np.array(pos, float), np.array(head, float), None, raw)
    np.testing.assert_allclose(d[0], 0.5 * (np.array([1.0, 1.0, 0]) + np.array([1.0, 0, 0])), atol=1e-9)
    # nobody seen: the (unit) heading either way
    d = couzin_directions(np.array([[0, 0, 0], [100.0, 0, 0]]), np.array([[0, 3.0, 4.0], N]), None, raw)
    np.testing.assert_allclose(d[0], [0, 0.6, 0.8], atol=1e-12)
