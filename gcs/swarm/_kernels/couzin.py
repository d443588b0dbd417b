"""The Couzin zones: the pair scan and the zone selection of the seed's eqs. (1)-(4).

No ``fastmath``: the all-pairs and cell-list paths must produce bit-identical results, which
needs the same floating-point operations per pair; the zone sums are order-independent
because they are accumulated in fixed point (see below).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gcs.swarm._kernels.arrays import _TINY, _norm3, unit_rows
from gcs.swarm._kernels.cells import _bucket_ranges, _grid_ranges, build_cells, dense_cells, dense_cells_xyz
from gcs.swarm._kernels.walls import closest_away, segment_blocked

#
# The zone sums are accumulated in 64-bit fixed point (2**-40 per unit): integer addition is
# associative, so the result does not depend on the order in which neighbours are visited.
# That is what makes the all-pairs and the cell-list searches bit-identical without sorting
# neighbour lists. Each term is a unit vector component (|c| <= 1), so sums over up to ~8e6
# neighbours cannot overflow; the quantisation (1e-12) is far below anything that matters.

_FIX = float(2**40)
CROWDED_CELL = 12  # mean agents per occupied r_a cell above which the cell list uses r_a/2 cells
Z_SLICES = 4  # the cell list's r_a columns are cut into this many slices per r_a down
# the cell list's dense grid may have this many cells per agent over the bounding box before the
# spatial hash takes over: a swarm split into groups that fly apart keeps the grid (at N = 10 000
# after 300 steps of the benchmark, a 210 m box: 4.7 ms on the grid against 7.0 ms hashed, whose
# 27 buckets per agent cannot skip the columns before t's); zeroing and summing the empty cells
# costs a few cycles per cell
DENSE_CELLS_PER_AGENT = 32


@njit(cache=True)
def _occupied(start):
    """How many cells of a grid (bucket starts, C+1) hold at least one agent."""
    n = 0
    for c in range(start.shape[0] - 1):
        if start[c + 1] > start[c]:
            n += 1
    return n


@njit(cache=True, error_model="numpy")
def _scan(sp, qh, acc, t, ranges, n_ranges, rr2, ro2, ra2, cos_half, see_all, close2):
    """Add the pairs (t, s), s in the row ranges [ranges[k, 0], ranges[k, 1]), k < n_ranges,
    of rows of sp (position, unit heading) to the zone sums acc of both agents; qh holds
    the rows' unit headings in fixed point (``_quantise``), converted once per step.

    Each pair is seen from both sides at once: x_st = -x_ts exactly in floating point, and
    the fixed-point quantisation is odd (truncation toward zero), so each side gets exactly
    what it would get alone. Written out flat: helper functions here cost a factor of three.
    Agent t's own sums stay in registers until the end of its scan; whether a side sees the
    other is a 0/1 factor rather than a branch (it depends on the slow 1/sqrt, and a branch
    on it stalls the scan when mispredicted; 15 % faster at N = 10 000). No division by
    zero can happen (d2 > 0), so the numpy error model only drops the check. The ranges are
    uint64: an unsigned row index needs no negative-index wraparound on every load (9 %).
    Returns how many of the pairs are closer than sqrt(close2) (coincident ones included;
    close2 <= ra2), the safety count the scan gets for one comparison per pair in range.
    """
    px, py, pz = sp[t, 0], sp[t, 1], sp[t, 2]
    hx, hy, hz = sp[t, 3], sp[t, 4], sp[t, 5]
    qhx, qhy, qhz = qh[t, 0], qh[t, 1], qh[t, 2]
    n_r = n_o = n_a = 0
    rx = ry = rz = ox = oy = oz = ax = ay = az = 0
    close = 0
    for k in range(n_ranges):
        for s in range(ranges[k, 0], ranges[k, 1]):
            dx = sp[s, 0] - px
            dy = sp[s, 1] - py
            dz = sp[s, 2] - pz
            d2 = dx * dx + dy * dy + dz * dz
            if d2 >= ra2:  # out of range
                continue
            close += d2 < close2
            if d2 == 0.0:  # coincident: no direction
                continue
            inv = 1.0 / math.sqrt(d2)
            ux = dx * inv
            uy = dy * inv
            uz = dz * inv
            qx = int(ux * _FIX)
            qy = int(uy * _FIX)
            qz = int(uz * _FIX)
            ts = np.int64(see_all | (hx * ux + hy * uy + hz * uz >= cos_half))
            ss = np.int64(see_all | (-(sp[s, 3] * ux + sp[s, 4] * uy + sp[s, 5] * uz) >= cos_half))
            if d2 < rr2:  # repulsion: d_r = -sum x_ij
                n_r += ts
                rx -= qx * ts
                ry -= qy * ts
                rz -= qz * ts
                acc[s, 0] += ss
                acc[s, 3] += qx * ss
                acc[s, 4] += qy * ss
                acc[s, 5] += qz * ss
            elif d2 < ro2:  # orientation: d_o = sum v_j
                n_o += ts
                ox += qh[s, 0] * ts
                oy += qh[s, 1] * ts
                oz += qh[s, 2] * ts
                acc[s, 1] += ss
                acc[s, 6] += qhx * ss
                acc[s, 7] += qhy * ss
                acc[s, 8] += qhz * ss
            else:  # attraction: d_a = sum x_ij
                n_a += ts
                ax += qx * ts
                ay += qy * ts
                az += qz * ts
                acc[s, 2] += ss
                acc[s, 9] -= qx * ss
                acc[s, 10] -= qy * ss
                acc[s, 11] -= qz * ss
    acc[t, 0] += n_r
    acc[t, 1] += n_o
    acc[t, 2] += n_a
    acc[t, 3] += rx
    acc[t, 4] += ry
    acc[t, 5] += rz
    acc[t, 6] += ox
    acc[t, 7] += oy
    acc[t, 8] += oz
    acc[t, 9] += ax
    acc[t, 10] += ay
    acc[t, 11] += az
    return close


@njit(cache=True)
def _finish(i, acc, unit_h, include_self, normalise, out):
    """Eq. (4): choose and combine the zone sums acc (12,) of agent i. ``normalise``: unit
    d_i, with the two-zone case 0.5*(d_o/|d_o| + d_a/|d_a|) (Couzin 2002); otherwise the
    sums as the seed prints them, 0.5*(d_o + d_a) in the two-zone case."""
    hx, hy, hz = unit_h[i, 0], unit_h[i, 1], unit_h[i, 2]
    n_r, n_o, n_a = acc[0], acc[1], acc[2]
    if n_r > 0:
        x, y, z = acc[3] / _FIX, acc[4] / _FIX, acc[5] / _FIX
    elif n_o > 0 or n_a > 0:
        if n_o > 0 and include_self:
            acc[6] += int(hx * _FIX)
            acc[7] += int(hy * _FIX)
            acc[8] += int(hz * _FIX)
        ox, oy, oz = acc[6] / _FIX, acc[7] / _FIX, acc[8] / _FIX
        ax, ay, az = acc[9] / _FIX, acc[10] / _FIX, acc[11] / _FIX
        if n_o > 0 and n_a > 0 and not normalise:
            x = 0.5 * (ox + ax)
            y = 0.5 * (oy + ay)
            z = 0.5 * (oz + az)
        elif n_o > 0 and n_a > 0:
            no = _norm3(ox, oy, oz)
            na = _norm3(ax, ay, az)
            x = y = z = 0.0
            if no > _TINY:
                x += ox / no
                y += oy / no
                z += oz / no
            if na > _TINY:
                x += ax / na
                y += ay / na
                z += az / na
            x *= 0.5
            y *= 0.5
            z *= 0.5
        elif n_o > 0:
            x, y, z = ox, oy, oz
        else:
            x, y, z = ax, ay, az
    else:
        x, y, z = hx, hy, hz
    n = _norm3(x, y, z)
    if n > _TINY:
        if not normalise:
            n = 1.0
        out[i, 0] = x / n
        out[i, 1] = y / n
        out[i, 2] = z / n
    else:  # the social terms cancelled exactly: keep the heading
        out[i, 0] = hx
        out[i, 1] = hy
        out[i, 2] = hz


@njit(cache=True)
def _copy_inactive(active, unit_h, out):
    for i in range(active.shape[0]):
        if not active[i]:
            out[i, 0] = unit_h[i, 0]
            out[i, 1] = unit_h[i, 1]
            out[i, 2] = unit_h[i, 2]


@njit(cache=True)
def _gather(pos, unit_h, order):
    """Rows (m, 6): position and unit heading of the agents order[...], contiguous."""
    m = order.shape[0]
    sp = np.empty((m, 6))
    for s in range(m):
        j = order[s]
        sp[s, 0] = pos[j, 0]
        sp[s, 1] = pos[j, 1]
        sp[s, 2] = pos[j, 2]
        sp[s, 3] = unit_h[j, 0]
        sp[s, 4] = unit_h[j, 1]
        sp[s, 5] = unit_h[j, 2]
    return sp


@njit(cache=True)
def _quantise(sp):
    """(m, 3) int64: the unit headings of the rows sp[:, 3:6] in fixed point."""
    m = sp.shape[0]
    qh = np.empty((m, 3), dtype=np.int64)
    for s in range(m):
        qh[s, 0] = int(sp[s, 3] * _FIX)
        qh[s, 1] = int(sp[s, 4] * _FIX)
        qh[s, 2] = int(sp[s, 5] * _FIX)
    return qh


@njit(cache=True)
def _finish_all(order, acc, unit_h, include_self, normalise, out, counts):
    """Eq. (4) for every scanned agent; ``counts`` (N, 3) receives each one's n_r, n_o, n_a
    (the neighbours it sees in each zone) when it has rows (an empty array: not wanted)."""
    want = counts.shape[0] > 0
    for t in range(order.shape[0]):
        if want:
            i = order[t]
            counts[i, 0] = acc[t, 0]
            counts[i, 1] = acc[t, 1]
            counts[i, 2] = acc[t, 2]
        _finish(order[t], acc[t], unit_h, include_self, normalise, out)


@njit(cache=True, error_model="numpy")
def _unsee(sp, qh, acc, t, s, rr2, ro2, ra2, cos_half, see_all):
    """Take the pair (t, s) back out of the zone sums: exactly what ``_scan`` added for it
    (the same operations on the same numbers, negated; fixed point makes it exact)."""
    dx = sp[s, 0] - sp[t, 0]
    dy = sp[s, 1] - sp[t, 1]
    dz = sp[s, 2] - sp[t, 2]
    d2 = dx * dx + dy * dy + dz * dz
    if d2 >= ra2 or d2 == 0.0:
        return
    inv = 1.0 / math.sqrt(d2)
    ux = dx * inv
    uy = dy * inv
    uz = dz * inv
    qx = int(ux * _FIX)
    qy = int(uy * _FIX)
    qz = int(uz * _FIX)
    ts = np.int64(see_all | (sp[t, 3] * ux + sp[t, 4] * uy + sp[t, 5] * uz >= cos_half))
    ss = np.int64(see_all | (-(sp[s, 3] * ux + sp[s, 4] * uy + sp[s, 5] * uz) >= cos_half))
    if d2 < rr2:
        acc[t, 0] -= ts
        acc[t, 3] += qx * ts
        acc[t, 4] += qy * ts
        acc[t, 5] += qz * ts
        acc[s, 0] -= ss
        acc[s, 3] -= qx * ss
        acc[s, 4] -= qy * ss
        acc[s, 5] -= qz * ss
    elif d2 < ro2:
        acc[t, 1] -= ts
        acc[t, 6] -= qh[s, 0] * ts
        acc[t, 7] -= qh[s, 1] * ts
        acc[t, 8] -= qh[s, 2] * ts
        acc[s, 1] -= ss
        acc[s, 6] -= qh[t, 0] * ss
        acc[s, 7] -= qh[t, 1] * ss
        acc[s, 8] -= qh[t, 2] * ss
    else:
        acc[t, 2] -= ts
        acc[t, 9] -= qx * ts
        acc[t, 10] -= qy * ts
        acc[t, 11] -= qz * ts
        acc[s, 2] -= ss
        acc[s, 9] += qx * ss
        acc[s, 10] += qy * ss
        acc[s, 11] += qz * ss


@njit(cache=True)
def _occlude(sp, qh, acc, boxes, rr2, ro2, ra2, cos_half, see_all):
    """Line of sight: remove from the zone sums every pair in range whose segment passes
    through a solid column (``walls.segment_blocked``). Only agents within r_a of a solid can
    be in such a pair, so the pass is over those. Returns how many pairs were removed."""
    m = sp.shape[0]
    if boxes.shape[0] == 0 or m < 2:
        return 0
    ra = math.sqrt(ra2)
    near = np.empty(m, dtype=np.int64)
    nn = 0
    for t in range(m):
        for b in range(boxes.shape[0]):
            d, _, _ = closest_away(sp[t, 0], sp[t, 1], boxes[b, 0], boxes[b, 1], boxes[b, 2], boxes[b, 3])
            if d < ra:
                near[nn] = t
                nn += 1
                break
    removed = 0
    for a in range(nn):
        t = near[a]
        for b in range(a + 1, nn):
            s = near[b]
            dx = sp[s, 0] - sp[t, 0]
            dy = sp[s, 1] - sp[t, 1]
            dz = sp[s, 2] - sp[t, 2]
            if dx * dx + dy * dy + dz * dz >= ra2:
                continue
            if segment_blocked(sp[t, 0], sp[t, 1], sp[s, 0], sp[s, 1], boxes):
                _unsee(sp, qh, acc, t, s, rr2, ro2, ra2, cos_half, see_all)
                removed += 1
    return removed


@njit(cache=True)
def couzin_allpairs(pos, head, active, rr2, ro2, ra2, cos_half, see_all, include_self, normalise, close2, boxes, out,
                    counts):
    unit_h = np.empty_like(head)
    unit_rows(head, head, unit_h)
    _copy_inactive(active, unit_h, out)
    idx = np.flatnonzero(active)
    m = idx.shape[0]
    sp = _gather(pos, unit_h, idx)
    qh = _quantise(sp)
    acc = np.zeros((m, 12), dtype=np.int64)
    ranges = np.empty((1, 2), dtype=np.uint64)
    close = 0
    for t in range(m):
        ranges[0, 0] = np.uint64(t + 1)
        ranges[0, 1] = np.uint64(m)
        close += _scan(sp, qh, acc, t, ranges, 1, rr2, ro2, ra2, cos_half, see_all, close2)
    _occlude(sp, qh, acc, boxes, rr2, ro2, ra2, cos_half, see_all)
    _finish_all(idx, acc, unit_h, include_self, normalise, out, counts)
    return close


@njit(cache=True)
def couzin_celllist(pos, head, active, rr2, ro2, ra2, cos_half, see_all, include_self, normalise, close2, boxes, out,
                    counts):
    unit_h = np.empty_like(head)
    unit_rows(head, head, unit_h)
    _copy_inactive(active, unit_h, out)
    idx = np.flatnonzero(active)
    m_all = idx.shape[0]
    close = 0
    if m_all == 0:
        return close
    # Cells a hair larger than r_a/reach across and r_a/zreach down, so that no neighbour is
    # more than reach (zreach) cells away. Columns of r_a in (north, east) cut in slices of
    # r_a/Z_SLICES down scan 3 x 3 x (2 + 1/Z_SLICES) r_a^3 in 5 runs of rows per agent; cubes
    # of r_a/2, 2.5^3 r_a^3, 42 % fewer candidates than r_a cubes but in 13 runs, which pays
    # only where the occupied cells are crowded (measured at N = 10 000: r_a columns 7 %
    # faster at 6 agents per r_a^3, slices of them 3 % more; r_a/2 cubes 10-20 % faster from
    # 19 agents per r_a^3 up)
    ra = math.sqrt(ra2) * (1.0 + 1e-9)
    reach = 1
    zreach = Z_SLICES
    max_cells = DENSE_CELLS_PER_AGENT * m_all + 1024
    cells, dims, start, order = dense_cells_xyz(pos, idx, ra, ra / Z_SLICES, max_cells)
    if start.shape[0] == 0:  # too many slices: whole r_a cubes
        zreach = 1
        cells, dims, start, order = dense_cells(pos, idx, ra, max_cells)
    if start.shape[0] > 0 and m_all * zreach > CROWDED_CELL * _occupied(start):
        cells2, dims2, start2, order2 = dense_cells(pos, idx, ra / 2.0, max_cells)
        if start2.shape[0] > 0:
            reach = zreach = 2
            cells, dims, start, order = cells2, dims2, start2, order2
    if start.shape[0] > 0:
        # rows in cell order, so the scan reads memory in sequence
        sp = _gather(pos, unit_h, order)
        qh = _quantise(sp)
        acc = np.zeros((m_all, 12), dtype=np.int64)
        nz = dims[2]
        ranges = np.empty((25, 2), dtype=np.uint64)  # (2 * reach + 1)^2 columns at most
        for t in range(m_all):
            i = order[t]
            cx, cy, cz = cells[i, 0], cells[i, 1], cells[i, 2]
            z0 = max(cz - zreach, 0)
            z1 = min(cz + zreach, nz - 1)
            nr = _grid_ranges(cx, cy, z0, z1, reach, dims, start, t, ranges)
            close += _scan(sp, qh, acc, t, ranges, nr, rr2, ro2, ra2, cos_half, see_all, close2)
        _occlude(sp, qh, acc, boxes, rr2, ro2, ra2, cos_half, see_all)
        _finish_all(order, acc, unit_h, include_self, normalise, out, counts)
        return close
    # a sparse, spread-out swarm: a spatial hash instead of a dense grid (rows in index order)
    cells, hstart, horder, mask = build_cells(pos, idx, math.sqrt(ra2) * (1.0 + 1e-9))
    # rows sorted by bucket: a bucket is a contiguous run of rows, and the pair (t, s) is
    # visited once, from the smaller row (adjacency of cells is symmetric; a hash collision
    # only adds rows that are out of range anyway)
    sp = _gather(pos, unit_h, horder)
    qh = _quantise(sp)
    acc = np.zeros((m_all, 12), dtype=np.int64)
    buckets = np.empty(27, dtype=np.int64)
    ranges = np.empty((27, 2), dtype=np.uint64)
    for t in range(m_all):
        i = horder[t]
        nr = _bucket_ranges(cells[i, 0], cells[i, 1], cells[i, 2], mask, buckets, hstart, t, ranges)
        close += _scan(sp, qh, acc, t, ranges, nr, rr2, ro2, ra2, cos_half, see_all, close2)
    _occlude(sp, qh, acc, boxes, rr2, ro2, ra2, cos_half, see_all)
    _finish_all(horder, acc, unit_h, include_self, normalise, out, counts)
    return close
