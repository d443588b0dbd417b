"""Neighbour grids: a spatial hash and dense grids of cells, and the row ranges a scan visits.

Shared by the Couzin scan (``couzin.py``) and the neighbour metrics (``metrics.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _hash_cell(cx: int, cy: int, cz: int, mask: int) -> int:
    return ((cx * 73856093) ^ (cy * 19349663) ^ (cz * 83492791)) & mask


@njit(cache=True)
def build_cells(pos: np.ndarray, idx: np.ndarray, cell_m: float):
    """Spatial hash of the agents ``idx`` (ascending) with cubic cells of ``cell_m``.

    Returns (cell coords (N,3) int64, bucket start (B+1,), agents by bucket (len(idx),), mask).
    Buckets keep agents in ascending index order (a stable counting sort).
    """
    n_all = pos.shape[0]
    m = idx.shape[0]
    nb = 1
    while nb < 2 * m:
        nb *= 2
    mask = nb - 1
    cells = np.zeros((n_all, 3), dtype=np.int64)
    keys = np.empty(m, dtype=np.int64)
    start = np.zeros(nb + 1, dtype=np.int64)
    inv = 1.0 / cell_m
    for k in range(m):
        i = idx[k]
        cx = int(math.floor(pos[i, 0] * inv))
        cy = int(math.floor(pos[i, 1] * inv))
        cz = int(math.floor(pos[i, 2] * inv))
        cells[i, 0] = cx
        cells[i, 1] = cy
        cells[i, 2] = cz
        h = _hash_cell(cx, cy, cz, mask)
        keys[k] = h
        start[h + 1] += 1
    for b in range(nb):
        start[b + 1] += start[b]
    fill = start[:-1].copy()
    order = np.empty(m, dtype=np.int64)
    for k in range(m):
        h = keys[k]
        order[fill[h]] = idx[k]
        fill[h] += 1
    return cells, start, order, mask


@njit(cache=True)
def _near_buckets(cx: int, cy: int, cz: int, mask: int, buckets: np.ndarray) -> int:
    """The distinct hash buckets of the 27 cells around (cx, cy, cz); returns their count."""
    nbk = 0
    for ox in range(-1, 2):
        for oy in range(-1, 2):
            for oz in range(-1, 2):
                h = _hash_cell(cx + ox, cy + oy, cz + oz, mask)
                dup = False
                for q in range(nbk):
                    if buckets[q] == h:
                        dup = True
                        break
                if not dup:
                    buckets[nbk] = h
                    nbk += 1
    return nbk


@njit(cache=True)
def _grid_ranges(cx, cy, z0, z1, reach, dims, start, t, ranges):
    """The row ranges of a dense grid (rows in cell-key order) that hold pairs (t, s > t) of the
    agent in column (cx, cy): the columns within ``reach``, cells z0..z1 down each. Rows > t are
    exactly the pairs not yet seen, and the columns before t's (x < cx, or x == cx and y < cy)
    hold none of them. Returns how many ranges were written."""
    ny = dims[1]
    nz = dims[2]
    nr = 0
    for x in range(cx, min(cx + reach + 1, dims[0])):
        for y in range(cy if x == cx else max(cy - reach, 0), min(cy + reach + 1, ny)):
            base = (x * ny + y) * nz
            s0 = max(start[base + z0], t + 1)
            s1 = start[base + z1 + 1]
            if s0 < s1:
                ranges[nr, 0] = np.uint64(s0)
                ranges[nr, 1] = np.uint64(s1)
                nr += 1
    return nr


@njit(cache=True)
def _bucket_ranges(cx, cy, cz, mask, buckets, start, t, ranges):
    """The row ranges of a spatial hash (rows in bucket order: a bucket is a contiguous run)
    that hold pairs (t, s > t) around cell (cx, cy, cz). Returns how many were written."""
    nbk = _near_buckets(cx, cy, cz, mask, buckets)
    nr = 0
    for q in range(nbk):
        b = buckets[q]
        s0 = max(start[b], t + 1)
        if s0 < start[b + 1]:
            ranges[nr, 0] = np.uint64(s0)
            ranges[nr, 1] = np.uint64(start[b + 1])
            nr += 1
    return nr


@njit(cache=True)
def dense_cells(pos, idx, cell_m, max_cells):
    """Agents idx sorted into a dense grid of cubic cells, or an empty grid if it would need
    more than max_cells cells (the caller then uses the hash). Returns
    (cell coords (N,3), dims (3,), start (C+1,), order (len(idx),)), stable in index order."""
    return dense_cells_xyz(pos, idx, cell_m, cell_m, max_cells)


@njit(cache=True)
def dense_cells_xyz(pos, idx, cell_xy_m, cell_z_m, max_cells):
    """``dense_cells`` with cells of cell_xy_m across (north, east) and cell_z_m down."""
    n_all = pos.shape[0]
    m = idx.shape[0]
    inv = np.array([1.0 / cell_xy_m, 1.0 / cell_xy_m, 1.0 / cell_z_m])
    cells = np.zeros((n_all, 3), dtype=np.int64)
    lo = np.full(3, np.iinfo(np.int64).max, dtype=np.int64)
    hi = np.full(3, np.iinfo(np.int64).min, dtype=np.int64)
    for k in range(m):
        i = idx[k]
        for a in range(3):
            c = int(math.floor(pos[i, a] * inv[a]))
            cells[i, a] = c
            if c < lo[a]:
                lo[a] = c
            if c > hi[a]:
                hi[a] = c
    dims = np.zeros(3, dtype=np.int64)
    total = 1
    for a in range(3):
        dims[a] = hi[a] - lo[a] + 1 if m > 0 else 1
        total *= dims[a]
        if total > max_cells:
            return cells, dims, np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    start = np.zeros(total + 1, dtype=np.int64)
    keys = np.empty(m, dtype=np.int64)
    for k in range(m):
        i = idx[k]
        for a in range(3):
            cells[i, a] -= lo[a]
        key = (cells[i, 0] * dims[1] + cells[i, 1]) * dims[2] + cells[i, 2]
        keys[k] = key
        start[key + 1] += 1
    for c in range(total):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(m, dtype=np.int64)
    for k in range(m):
        order[fill[keys[k]]] = idx[k]
        fill[keys[k]] += 1
    return cells, dims, start, order
