"""Order parameters and group metrics on constructed configurations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.swarm import centroid, count_groups, milling, nearest_neighbour_distances, polarisation
from gcs.swarm.metrics import close_pair_count


def ring(n=24, radius=5.0, sense=1.0):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pos = np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)], axis=1) + [10, -3, -20]
    head = sense * np.stack([-np.sin(a), np.cos(a), np.zeros(n)], axis=1)
    return pos, head


def test_all_aligned_is_fully_polarised_and_not_milling():
    pos = np.random.default_rng(0).normal(size=(50, 3))
    head = np.tile([0.0, 2.0, 0.0], (50, 1))  # not unit: normalised inside
    assert polarisation(head, None) == pytest.approx(1.0)
    assert milling(pos, head, None) < 0.3


def test_rotating_ring_mills_and_is_not_polarised():
    for sense in (1.0, -1.0):
        pos, head = ring(sense=sense)
        assert milling(pos, head, None) == pytest.approx(1.0)
        assert polarisation(head, None) == pytest.approx(0.0, abs=1e-12)


def test_opposed_pairs_cancel_and_only_active_agents_count():
    head = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0]])
    assert polarisation(head, np.array([True, True, False])) == pytest.approx(0.0)
    assert polarisation(head, np.array([True, False, True])) == pytest.approx(np.sqrt(2) / 2)
    assert polarisation(head, np.zeros(3, bool)) == 0.0


def test_centroid_and_nearest_neighbours():
    pos = np.array([[0.0, 0, 0], [1.0, 0, 0], [3.0, 0, 0], [100.0, 0, 0]])
    active = np.array([True, True, True, False])
    np.testing.assert_allclose(centroid(pos, active), [4 / 3, 0, 0])
    np.testing.assert_allclose(nearest_neighbour_distances(pos, active), [1.0, 1.0, 2.0])
    assert np.isinf(nearest_neighbour_distances(pos[:1], None)).all()


def test_groups_are_connected_components():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(30, 3))
    b = rng.normal(size=(30, 3)) + [100, 0, 0]
    chain = np.array([[0.0, 0, 0], [1.5, 0, 0], [3.0, 0, 0], [4.5, 0, 0]])  # linked only in a chain
    assert count_groups(np.vstack([a, b]), None, 17.0) == 2
    assert count_groups(chain, None, 1.6) == 1
    assert count_groups(chain, None, 1.4) == 4
    assert count_groups(chain, np.array([True, True, False, True]), 1.6) == 2
    assert count_groups(chain[:0], None, 2.0) == 0


@pytest.mark.parametrize("spread", ["uniform", "clustered"])
def test_nearest_neighbours_on_the_grid_path_match_brute_force(spread):
    rng = np.random.default_rng(4)
    n = 2200  # above the all-pairs threshold
    pos = rng.random((n, 3)) * 60 if spread == "uniform" else rng.normal(size=(n, 3)) * [40, 5, 0.5]
    pos[:5] = [500.0, 0.0, 0.0] + rng.random((5, 3))  # a far-away knot: the fallback scan
    active = rng.random(n) < 0.95
    p = pos[active]
    brute = np.empty(len(p))
    for lo in range(0, len(p), 400):
        d2 = ((p[lo:lo + 400, None, :] - p[None, :, :]) ** 2).sum(-1)
        d2[np.arange(d2.shape[0]), np.arange(lo, lo + d2.shape[0])] = np.inf
        brute[lo:lo + 400] = np.sqrt(d2.min(axis=1))
    np.testing.assert_allclose(nearest_neighbour_distances(pos, active), brute, rtol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(0, 150),
    scale=st.sampled_from([0.2, 2.0, 30.0, 1e5]),  # 1e5: spread out, the hash path
    lattice=st.sampled_from([0.0, 0.25, 0.5]),  # snap to a grid: agents on cell corners and faces
    radius=st.floats(0.05, 3.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_close_pair_count_matches_brute_force(n, scale, lattice, radius, seed):
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, 3)) * scale
    if lattice:
        pos = np.round(pos / lattice) * lattice
    if n > 3:
        pos[1] = pos[0]  # coincident
        pos[2] = pos[0] + [radius, 0.0, 0.0]  # exactly at the radius: not closer than it
    active = rng.random(n) < 0.85
    p = pos[active]
    d2 = ((p[:, None] - p[None]) ** 2).sum(axis=2)  # the kernel's own test: d^2 < r*r
    assert close_pair_count(pos, active, radius) == int(np.triu(d2 < radius * radius, 1).sum())
