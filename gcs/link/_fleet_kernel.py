"""The Fleet's per-sysid gathers and the local -> world transform in one compiled call.

``FleetTable.build`` was a dozen fancy-index gathers, two ``einsum`` and the masking of
unaligned velocities: each a small call, and a tick pays for every small call several times
over in flight (docs/loop.md, "Loop cost"). Same values to the bit: the products are summed in
the order ``np.einsum("nij,nj->ni")`` sums them, ``(r0 p0 + r2 p2) + r1 p1``
(tests/link/test_fleet_kernel.py). Numpy and numba only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["gather_fleet"]


@njit(cache=True)
def gather_fleet(idx, pos_local_t, vel_local_t, rot_t, offset_t, aligned_t, glob_t, home_t, origin_t, att_t):
    """(pos_local, vel_local, pos_world, vel_world, global, home, origin, attitude, aligned) of
    the rows ``idx``; world = R local (+ offset for positions), velocity NaN where not aligned."""
    n = idx.shape[0]
    pos_local = np.empty((n, 3))
    vel_local = np.empty((n, 3))
    pos_world = np.empty((n, 3))
    vel_world = np.empty((n, 3))
    glob = np.empty((n, 3))
    home = np.empty((n, 3))
    origin = np.empty((n, 3))
    att = np.empty((n, 3))
    aligned = np.empty(n, dtype=np.bool_)
    for t in range(n):
        s = idx[t]
        aligned[t] = aligned_t[s]
        for k in range(3):
            pos_local[t, k] = pos_local_t[s, k]
            vel_local[t, k] = vel_local_t[s, k]
            glob[t, k] = glob_t[s, k]
            home[t, k] = home_t[s, k]
            origin[t, k] = origin_t[s, k]
            att[t, k] = att_t[s, k]
        for k in range(3):
            r0, r1, r2 = rot_t[s, k, 0], rot_t[s, k, 1], rot_t[s, k, 2]
            pw = (r0 * pos_local[t, 0] + r2 * pos_local[t, 2]) + r1 * pos_local[t, 1]
            pos_world[t, k] = pw + offset_t[s, k]
            vw = (r0 * vel_local[t, 0] + r2 * vel_local[t, 2]) + r1 * vel_local[t, 1]
            vel_world[t, k] = vw if aligned[t] else math.nan
    return pos_local, vel_local, pos_world, vel_world, glob, home, origin, att, aligned
