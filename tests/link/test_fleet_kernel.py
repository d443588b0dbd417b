"""gcs.link: the Fleet's compiled gathers (``_fleet_kernel.gather_fleet``) equal the numpy
gathers and ``einsum`` transform they replace, to the bit, on random tables."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs.link._fleet_kernel import gather_fleet


def _reference(idx, pos_local_t, vel_local_t, rot_t, offset_t, aligned_t, glob_t, home_t, origin_t, att_t):
    rot = rot_t[idx]
    aligned = aligned_t[idx]
    pos_world = np.einsum("nij,nj->ni", rot, pos_local_t[idx]) + offset_t[idx]
    vel_world = np.einsum("nij,nj->ni", rot, vel_local_t[idx])
    vel_world[~aligned] = np.nan
    return (pos_local_t[idx], vel_local_t[idx], pos_world, vel_world, glob_t[idx], home_t[idx], origin_t[idx],
            att_t[idx], aligned)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0, 1, 3, 16, 64, 254]))
def test_gather_fleet_equals_numpy(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    tables = [rng.normal(size=(256, 3)) * 100 for _ in range(2)]
    rot = rng.normal(size=(256, 3, 3))
    offset = rng.normal(size=(256, 3)) * 1000
    aligned = rng.random(256) < 0.8
    others = [rng.normal(size=(256, 3)) for _ in range(4)]
    for t in (*tables, offset, *others):
        t[rng.random(256) < 0.1] = np.nan  # rows never heard
    idx = np.sort(rng.choice(256, n, replace=False)).astype(np.intp)
    args = (idx, tables[0], tables[1], rot, offset, aligned, *others)
    for got, want in zip(gather_fleet(*args), _reference(*args), strict=True):
        assert got.shape == want.shape and got.dtype == want.dtype
        assert np.array_equal(got, want, equal_nan=True)
