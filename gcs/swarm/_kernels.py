"""Numba kernels behind ``gcs.swarm``: the Couzin zones, the neighbour search, turning.

Everything here takes contiguous float64 / int64 / bool arrays and writes into a caller-given
output, so each kernel compiles once (``cache=True`` keeps the machine code between
processes). No ``fastmath``: the all-pairs and cell-list paths must produce bit-identical
results, which needs the same floating-point operations per pair; the zone sums are
order-independent because they are accumulated in fixed point (see below).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_TINY = 1e-12


def as_f64(a: object) -> np.ndarray:
    """A C-contiguous, *writable* float64 array (copied only when needed).

    Numba compiles a separate specialisation for read-only arrays (and ``SwarmState`` holds
    read-only ones); passing one kind everywhere keeps it to one compile per kernel.
    """
    arr = np.asarray(a, dtype=np.float64)
    if not (arr.flags.c_contiguous and arr.flags.writeable):
        arr = np.array(arr, dtype=np.float64, order="C")
    return arr


def as_bool(a: object, n: int) -> np.ndarray:
    """A C-contiguous, writable (n,) bool array; None means all True."""
    if a is None:
        return np.ones(n, dtype=np.bool_)
    arr = np.asarray(a, dtype=np.bool_)
    if arr.shape != (n,):
        arr = np.broadcast_to(arr, (n,))
    if not (arr.flags.c_contiguous and arr.flags.writeable):
        arr = np.array(arr, dtype=np.bool_, order="C")
    return arr


# ----------------------------------------------------------------------------- helpers


@njit(cache=True)
def _norm3(x: float, y: float, z: float) -> float:
    return math.sqrt(x * x + y * y + z * z)


@njit(cache=True)
def unit_rows(v: np.ndarray, fallback: np.ndarray, out: np.ndarray) -> None:
    """out[i] = v[i]/|v[i]|, or fallback[i]/|fallback[i]| when v[i] is ~0 or not finite."""
    for i in range(v.shape[0]):
        x, y, z = v[i, 0], v[i, 1], v[i, 2]
        n = _norm3(x, y, z)
        if not (n > _TINY and math.isfinite(n)):
            x, y, z = fallback[i, 0], fallback[i, 1], fallback[i, 2]
            n = _norm3(x, y, z)
        out[i, 0] = x / n
        out[i, 1] = y / n
        out[i, 2] = z / n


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


# ----------------------------------------------------------------------------- Couzin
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
def _finish_all(order, acc, unit_h, include_self, normalise, out):
    for t in range(order.shape[0]):
        _finish(order[t], acc[t], unit_h, include_self, normalise, out)


@njit(cache=True)
def couzin_allpairs(pos, head, active, rr2, ro2, ra2, cos_half, see_all, include_self, normalise, close2, out):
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
    _finish_all(idx, acc, unit_h, include_self, normalise, out)
    return close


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


@njit(cache=True)
def couzin_celllist(pos, head, active, rr2, ro2, ra2, cos_half, see_all, include_self, normalise, close2, out):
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
        _finish_all(order, acc, unit_h, include_self, normalise, out)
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
    _finish_all(horder, acc, unit_h, include_self, normalise, out)
    return close


# ----------------------------------------------------------------------------- turning


@njit(cache=True)
def _perp_basis(x, y, z):
    """Two unit vectors perpendicular to the unit (x, y, z) and to each other."""
    if abs(z) < 0.9:  # e1 = v x down
        ex, ey, ez = y, -x, 0.0
    else:  # e1 = v x north
        ex, ey, ez = 0.0, z, -y
    n = _norm3(ex, ey, ez)
    ex /= n
    ey /= n
    ez /= n
    fx = y * ez - z * ey
    fy = z * ex - x * ez
    fz = x * ey - y * ex
    return ex, ey, ez, fx, fy, fz


@njit(cache=True)
def _deflect(x, y, z, a, n1, n2):
    """The unit (x, y, z) rotated by angle a toward the direction n1*e1 + n2*e2 perpendicular
    to it (the wrapped-Gaussian noise); unchanged when that direction is degenerate."""
    ex, ey, ez, fx, fy, fz = _perp_basis(x, y, z)
    wx = n1 * ex + n2 * fx
    wy = n1 * ey + n2 * fy
    wz = n1 * ez + n2 * fz
    wn = _norm3(wx, wy, wz)
    if wn > _TINY:
        ca = math.cos(a)
        sa = math.sin(a)
        x = ca * x + sa * wx / wn
        y = ca * y + sa * wy / wn
        z = ca * z + sa * wz / wn
    return x, y, z


@njit(cache=True)
def turn(head, desired, active, max_turn, noise, noise_sd, noise_first, out):
    """Rotate toward desired by at most max_turn, with a deflection by noise_sd*noise[i,0] rad
    applied to the desired direction before the turn (noise_first, Couzin 2002) or to the
    heading after it. A zero or non-finite desired direction means the heading itself."""
    cmax = math.cos(max_turn)
    smax = math.sin(max_turn)
    use_noise = noise.shape[0] == head.shape[0] and noise_sd > 0.0
    for i in range(head.shape[0]):
        hx, hy, hz = head[i, 0], head[i, 1], head[i, 2]
        hn = _norm3(hx, hy, hz)
        hx /= hn
        hy /= hn
        hz /= hn
        if not active[i]:
            out[i, 0] = hx
            out[i, 1] = hy
            out[i, 2] = hz
            continue
        dx, dy, dz = desired[i, 0], desired[i, 1], desired[i, 2]
        dn = _norm3(dx, dy, dz)
        if dn > _TINY and math.isfinite(dn):
            dx /= dn
            dy /= dn
            dz /= dn
        else:
            dx, dy, dz = hx, hy, hz
        if use_noise and noise_first:
            dx, dy, dz = _deflect(dx, dy, dz, noise_sd * noise[i, 0], noise[i, 1], noise[i, 2])
        c = hx * dx + hy * dy + hz * dz
        if c >= cmax:  # within reach this step
            nx, ny, nz = dx, dy, dz
        else:
            ex = dx - c * hx
            ey = dy - c * hy
            ez = dz - c * hz
            en = _norm3(ex, ey, ez)
            if en > 1e-9:
                ex /= en
                ey /= en
                ez /= en
            else:  # desired exactly behind: turn about a fixed perpendicular
                ex, ey, ez, _, _, _ = _perp_basis(hx, hy, hz)
            nx = cmax * hx + smax * ex
            ny = cmax * hy + smax * ey
            nz = cmax * hz + smax * ez
        if use_noise and not noise_first:
            nx, ny, nz = _deflect(nx, ny, nz, noise_sd * noise[i, 0], noise[i, 1], noise[i, 2])
        n = _norm3(nx, ny, nz)
        out[i, 0] = nx / n
        out[i, 1] = ny / n
        out[i, 2] = nz / n


@njit(cache=True)
def move(pos, head, active, step_m, new_head, new_pos):
    """The end of a step, in place of numpy passes: new_pos = pos + (step_m * head) * active
    and new_head = head / |head| per row, with the operations (and so the bits) of
    ``pos + step_m * head * active[:, None]`` and of ``SwarmState``'s normalisation
    (``h / np.linalg.norm(h, axis=1)[:, None]``, whose norm sums x^2 + y^2 + z^2 in order)."""
    for i in range(head.shape[0]):
        a = 1.0 if active[i] else 0.0
        x, y, z = head[i, 0], head[i, 1], head[i, 2]
        new_pos[i, 0] = pos[i, 0] + (step_m * x) * a
        new_pos[i, 1] = pos[i, 1] + (step_m * y) * a
        new_pos[i, 2] = pos[i, 2] + (step_m * z) * a
        n = math.sqrt(x * x + y * y + z * z)
        new_head[i, 0] = x / n
        new_head[i, 1] = y / n
        new_head[i, 2] = z / n


# ----------------------------------------------------------------------------- metrics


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
    close_r, connected components of the 'closer than link_r' graph)."""
    m = idx.shape[0]
    if m == 0:
        return 0, 0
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
    if want_groups:
        for k in range(m):
            if _find(parent, k) == k:
                groups += 1
    return close, groups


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
