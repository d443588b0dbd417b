"""Kernels of the order parameters and group metrics: nearest neighbours, groups, local order,
the order sums, the autonomy sum and close pairs."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gcs.swarm._kernels.arrays import _norm3
from gcs.swarm._kernels.cells import _bucket_ranges, _grid_ranges, _hash_cell, build_cells, dense_cells


@njit(cache=True)
def _nearest_brute(pos, idx, a):
    i = idx[a]
    best = np.inf
    for b in range(idx.shape[0]):
        if b != a:
            j = idx[b]
            dx = pos[j, 0] - pos[i, 0]
            dy = pos[j, 1] - pos[i, 1]
            dz = pos[j, 2] - pos[i, 2]
            d2 = dx * dx + dy * dy + dz * dz
            if d2 < best:
                best = d2
    return best


@njit(cache=True)
def _bounds(pos, idx):
    """The bounding box (lo, hi per axis) of the agents idx (inf, -inf when idx is empty)."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for k in range(idx.shape[0]):
        for a in range(3):
            v = pos[idx[k], a]
            lo[a] = min(lo[a], v)
            hi[a] = max(hi[a], v)
    return lo, hi


@njit(cache=True)
def nearest_distances(pos, idx, cell_hint_m):
    """Distance from each agent idx[k] to its nearest other agent in idx (inf if alone).

    A dense grid of cells of about ``cell_hint_m`` (the caller's estimate of a typical
    spacing; at least 1/32 of the extent): a neighbour found within one cell size is exact
    (anything nearer lies in the 27 cells around); agents with none that close fall back to
    a scan of everyone.
    """
    m = idx.shape[0]
    out = np.full(m, np.inf)
    if m < 2:
        return out
    lo, hi = _bounds(pos, idx)
    extent = max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])
    cell_m = max(cell_hint_m, extent / 32.0) * (1.0 + 1e-9)
    if m <= 2000 or not cell_m > 0.0:  # all pairs, each once
        for a in range(m):
            i = idx[a]
            for b in range(a + 1, m):
                j = idx[b]
                dx = pos[j, 0] - pos[i, 0]
                dy = pos[j, 1] - pos[i, 1]
                dz = pos[j, 2] - pos[i, 2]
                d2 = dx * dx + dy * dy + dz * dz
                if d2 < out[a]:
                    out[a] = d2
                if d2 < out[b]:
                    out[b] = d2
        return np.sqrt(out)
    cells, dims, start, order = dense_cells(pos, idx, cell_m, 8 * m + 1024)
    if start.shape[0] == 0:
        for a in range(m):
            out[a] = _nearest_brute(pos, idx, a)
        return np.sqrt(out)
    slot = np.empty(pos.shape[0], dtype=np.int64)
    for a in range(m):
        slot[idx[a]] = a
    ny = dims[1]
    nz = dims[2]
    c2 = cell_m * cell_m
    for a in range(m):
        i = idx[a]
        cx, cy, cz = cells[i, 0], cells[i, 1], cells[i, 2]
        best = np.inf
        for x in range(max(cx - 1, 0), min(cx + 2, dims[0])):
            for y in range(max(cy - 1, 0), min(cy + 2, ny)):
                base = (x * ny + y) * nz
                for s in range(start[base + max(cz - 1, 0)], start[base + min(cz + 1, nz - 1) + 1]):
                    j = order[s]
                    if j != i:
                        dx = pos[j, 0] - pos[i, 0]
                        dy = pos[j, 1] - pos[i, 1]
                        dz = pos[j, 2] - pos[i, 2]
                        d2 = dx * dx + dy * dy + dz * dz
                        if d2 < best:
                            best = d2
        if best > c2:  # nothing within one cell: the nearest may lie farther out
            best = _nearest_brute(pos, idx, a)
        out[slot[i]] = best
    return np.sqrt(out)


@njit(cache=True)
def _find(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@njit(cache=True)
def _dense_cell_m(lo, hi, cell_m, max_cells):
    """The smallest cell >= cell_m (in steps of 10 %, up to 8 cell_m) whose dense grid over
    the bounding box lo..hi fits in max_cells cells; 0 when even that does not fit."""
    c = cell_m * (1.0 + 1e-9)
    for _ in range(23):
        total = 1.0
        for a in range(3):
            total *= math.floor((hi[a] - lo[a]) / c) + 2.0
        if total <= max_cells:
            return c
        c *= 1.1
    return 0.0


@njit(cache=True)
def _pair_grid(pos, idx, cell_m, max_cells):
    """Rows of the agents idx sorted into cells of at least cell_m, for a scan of each pair
    once (see ``neighbour_pairs``): a dense grid of cells no smaller than cell_m (larger when
    the bounding box would need more than max_cells of them, up to 8 cell_m), else a
    spatial hash of cell_m. Returns (cells, dims, start, order, mask),
    mask < 0 for the dense grid."""
    lo, hi = _bounds(pos, idx)
    c = _dense_cell_m(lo, hi, cell_m, max_cells)
    if c > 0.0:
        cells, dims, start, order = dense_cells(pos, idx, c, max_cells)
        if start.shape[0] > 0:
            return cells, dims, start, order, -1
    cells, start, order, mask = build_cells(pos, idx, cell_m * (1.0 + 1e-9))
    return cells, np.zeros(3, dtype=np.int64), start, order, mask


@njit(cache=True)
def neighbour_pairs(pos, unit_h, idx, scan_r, link_r, local_r, close_r, want_nn, want_local, want_groups,
                    nn2, lo_acc, lo_cnt):
    """One pass over every pair of the agents idx closer than scan_r (>= the other radii),
    each pair once. Outputs by position k in idx: nn2[k] the squared distance to the nearest
    agent within link_r (inf if none), lo_acc[k] / lo_cnt[k] the sum of the unit headings
    (unit_h) of, and the number of, agents within local_r. Returns (pairs closer than
    close_r, connected components of the 'closer than link_r' graph, agents in the largest)."""
    m = idx.shape[0]
    if m == 0:
        return 0, 0, 0
    scan2 = scan_r * scan_r
    link2 = link_r * link_r
    local2 = local_r * local_r
    close2 = close_r * close_r
    slot = np.full(pos.shape[0], -1, dtype=np.int64)
    for k in range(m):
        slot[idx[k]] = k
    parent = np.arange(m)
    cells, dims, start, order, mask = _pair_grid(pos, idx, scan_r, 2 * m + 1024)
    rows = np.empty(m, dtype=np.int64)  # row t -> position in idx
    sp = np.empty((m, 3))
    for t in range(m):
        j = order[t]
        rows[t] = slot[j]
        sp[t, 0] = pos[j, 0]
        sp[t, 1] = pos[j, 1]
        sp[t, 2] = pos[j, 2]
    ranges = np.empty((27, 2), dtype=np.uint64)
    buckets = np.empty(27, dtype=np.int64)
    close = 0
    for t in range(m):
        i = order[t]
        cx, cy, cz = cells[i, 0], cells[i, 1], cells[i, 2]
        if mask < 0:  # dense grid: the 3x3x3 cells around t's, rows > t only
            nr = _grid_ranges(cx, cy, max(cz - 1, 0), min(cz + 1, dims[2] - 1), 1, dims, start, t, ranges)
        else:
            nr = _bucket_ranges(cx, cy, cz, mask, buckets, start, t, ranges)
        kt = rows[t]
        px, py, pz = sp[t, 0], sp[t, 1], sp[t, 2]
        for r in range(nr):
            for s in range(ranges[r, 0], ranges[r, 1]):
                dx = sp[s, 0] - px
                dy = sp[s, 1] - py
                dz = sp[s, 2] - pz
                d2 = dx * dx + dy * dy + dz * dz
                if d2 >= scan2:
                    continue
                ks = rows[s]
                if d2 < close2:
                    close += 1
                if d2 < link2:
                    if want_nn:
                        if d2 < nn2[kt]:
                            nn2[kt] = d2
                        if d2 < nn2[ks]:
                            nn2[ks] = d2
                    if want_groups:
                        ra = _find(parent, kt)
                        rb = _find(parent, ks)
                        if ra != rb:
                            parent[ra] = rb
                if want_local and d2 < local2:
                    j = order[s]
                    lo_cnt[kt] += 1
                    lo_cnt[ks] += 1
                    for c in range(3):
                        lo_acc[kt, c] += unit_h[j, c]
                        lo_acc[ks, c] += unit_h[i, c]
    groups = 0
    largest = 0
    if want_groups:
        size = np.zeros(m, dtype=np.int64)
        for k in range(m):
            root = _find(parent, k)
            size[root] += 1
            if root == k:
                groups += 1
        for k in range(m):
            if size[k] > largest:
                largest = size[k]
    return close, groups, largest


@njit(cache=True)
def local_order_rows(acc, cnt, head, idx, out):
    """out[k] = |acc[k] + v| / (1 + cnt[k]), v the unit heading of agent idx[k] (zero for a zero
    row), NaN where cnt[k] == 0: the numpy expression of ``metrics._local`` operation for
    operation (norms summed x^2 + y^2 + z^2 in order), in one pass."""
    for k in range(idx.shape[0]):
        i = idx[k]
        x, y, z = head[i, 0], head[i, 1], head[i, 2]
        n = math.sqrt(x * x + y * y + z * z)
        if n > 0.0:
            x /= n
            y /= n
            z /= n
        else:
            x = y = z = 0.0
        x += acc[k, 0]
        y += acc[k, 1]
        z += acc[k, 2]
        out[k] = math.sqrt(x * x + y * y + z * z) / (1.0 + cnt[k]) if cnt[k] != 0 else np.nan


@njit(cache=True)
def order_sums(pos, head, active, out):
    """out = (n, |sum v_i|, |sum r_ic x v_i|, centroid n/e/d, sum cos yaw_i, sum sin yaw_i) over
    the active agents, v_i the unit headings (zero rows count as zero), r_ic the unit vector
    from the centroid to agent i, yaw_i = atan2(v_e, v_n) (0 for a vertical heading)."""
    n = 0
    sx = sy = sz = 0.0
    cx = cy = cz = 0.0
    yc = ys = 0.0
    unit = np.zeros((pos.shape[0], 3))  # v_i, kept for the second pass (zero rows stay zero)
    for i in range(pos.shape[0]):
        if not active[i]:
            continue
        n += 1
        cx += pos[i, 0]
        cy += pos[i, 1]
        cz += pos[i, 2]
        h = _norm3(head[i, 0], head[i, 1], head[i, 2])
        if h > 0.0:
            unit[i, 0] = head[i, 0] / h
            unit[i, 1] = head[i, 1] / h
            unit[i, 2] = head[i, 2] / h
            sx += unit[i, 0]
            sy += unit[i, 1]
            sz += unit[i, 2]
        hh = math.sqrt(head[i, 0] * head[i, 0] + head[i, 1] * head[i, 1])
        if hh > 0.0:  # cos and sin of atan2(v_e, v_n)
            yc += head[i, 0] / hh
            ys += head[i, 1] / hh
        else:  # atan2(0, 0) = 0
            yc += 1.0
    out[0] = n
    if n == 0:
        for k in range(1, 8):
            out[k] = 0.0
        return
    cx /= n
    cy /= n
    cz /= n
    mx = my = mz = 0.0
    for i in range(pos.shape[0]):
        if not active[i]:
            continue
        rx, ry, rz = pos[i, 0] - cx, pos[i, 1] - cy, pos[i, 2] - cz
        r = _norm3(rx, ry, rz)
        vx, vy, vz = unit[i, 0], unit[i, 1], unit[i, 2]
        if r > 0.0 and (vx != 0.0 or vy != 0.0 or vz != 0.0):
            rx /= r
            ry /= r
            rz /= r
            mx += ry * vz - rz * vy
            my += rz * vx - rx * vz
            mz += rx * vy - ry * vx
    out[1] = _norm3(sx, sy, sz) / n
    out[2] = _norm3(mx, my, mz) / n
    out[3] = cx
    out[4] = cy
    out[5] = cz
    out[6] = yc
    out[7] = ys


@njit(cache=True)
def autonomy_sum(desired, alpha_u, active):
    """(sum over active agents of |d_i| / (|d_i| + |alpha u_i|), 1 where both are 0; count)."""
    total = 0.0
    n = 0
    for i in range(desired.shape[0]):
        if not active[i]:
            continue
        n += 1
        d = _norm3(desired[i, 0], desired[i, 1], desired[i, 2])
        u = _norm3(alpha_u[i, 0], alpha_u[i, 1], alpha_u[i, 2])
        total += d / (d + u) if d + u > 0.0 else 1.0
    return total, n


@njit(cache=True)
def _corner_block(p, inv, cell):
    """The upper index of the 2 cells along one axis nearest to coordinate p (cells of 1/inv,
    p in cell ``cell``): cell + 1 when p lies in the upper half of its cell, else cell. With
    cells of at least twice a radius r, everything within r of p lies in those 2 cells."""
    f = p * inv
    return cell + 1 if f - math.floor(f) >= 0.5 else cell


@njit(cache=True)
def close_pair_count(pos, idx, radius_m):
    """Pairs of the agents idx closer than radius_m, each once.

    Cells of at least 2 radius_m (a hair more): everything within radius_m of an agent lies
    in the 2x2x2 block of cells around the cell corner nearest to it, and that holds from
    both sides of a pair, so scanning the block for rows s > t sees each pair once, from
    its smaller row. A dense grid over the bounding box (cells grown up to 8x when the box
    would need more than 8 cells per agent; larger cells cost distance checks, more cells
    cost memory passes: 2 or 16 per agent are twice as slow at N = 10 000), else a spatial
    hash of 2 radius_m cells in which a bucket's agents
    count only if they are in the cell asked for (so collisions neither duplicate nor drop
    a pair). For radii far below the spacing (the minimum separation) this visits a few
    agents per agent: 0.53 ms at N = 10 000 against 1.1 ms for 27 hashed cells of radius_m.
    """
    m = idx.shape[0]
    if m < 2:
        return 0
    r2 = radius_m * radius_m
    cell_m = 2.0 * radius_m * (1.0 + 1e-6)
    max_cells = 8 * m + 1024
    lo, hi = _bounds(pos, idx)
    c = _dense_cell_m(lo, hi, cell_m, max_cells)
    dense = c > 0.0
    mask = 0
    if dense:
        cells, dims, start, order = dense_cells(pos, idx, c, max_cells)
        dense = start.shape[0] > 0
    if not dense:
        c = cell_m
        cells, start, order, mask = build_cells(pos, idx, c)
        dims = np.zeros(3, dtype=np.int64)
    inv = 1.0 / c
    rp = np.empty((m, 3))
    rc = np.empty((m, 3), dtype=np.int64)
    for s in range(m):
        j = order[s]
        for a in range(3):
            rp[s, a] = pos[j, a]
            rc[s, a] = cells[j, a]
    count = 0
    for t in range(m):
        px, py, pz = rp[t, 0], rp[t, 1], rp[t, 2]
        fx = _corner_block(px, inv, rc[t, 0])
        fy = _corner_block(py, inv, rc[t, 1])
        fz = _corner_block(pz, inv, rc[t, 2])
        if dense:  # rows in cell-key order: the block's two z cells are one run of rows
            ny = dims[1]
            nz = dims[2]
            z0 = max(fz - 1, 0)
            z1 = min(fz, nz - 1)
            for x in range(max(fx - 1, 0), min(fx + 1, dims[0])):
                for y in range(max(fy - 1, 0), min(fy + 1, ny)):
                    base = (x * ny + y) * nz
                    for s in range(max(start[base + z0], t + 1), start[base + z1 + 1]):
                        dx = rp[s, 0] - px
                        dy = rp[s, 1] - py
                        dz = rp[s, 2] - pz
                        if dx * dx + dy * dy + dz * dz < r2:
                            count += 1
            continue
        for qx in range(fx - 1, fx + 1):
            for qy in range(fy - 1, fy + 1):
                for qz in range(fz - 1, fz + 1):
                    b = _hash_cell(qx, qy, qz, mask)
                    for s in range(max(start[b], t + 1), start[b + 1]):
                        if rc[s, 0] != qx or rc[s, 1] != qy or rc[s, 2] != qz:
                            continue
                        dx = rp[s, 0] - px
                        dy = rp[s, 1] - py
                        dz = rp[s, 2] - pz
                        if dx * dx + dy * dy + dz * dz < r2:
                            count += 1
    return count
