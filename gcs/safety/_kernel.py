"""The whole safety layer as one numba kernel: dead reckoning, loss margins, environment and wall
bounds, fence, separation, fence again, speed clip (``filters.apply_safety_reference`` is the
same layer in numpy, one function per law, and the property tests' oracle).

It exists because the numpy layer is a few hundred small array calls per tick: a fixed cost of
about 0.25 ms even for 16 vehicles, and an (N,N) Gram matrix at 254. Here a tick is one call,
O(N^2) pair tests without temporaries. The arithmetic per element is the numpy layer's; only
the order of a few sums differs (a vehicle's corrections are added pair by pair, and pair
distances are exact differences instead of the Gram identity), so results agree to rounding.
No ``fastmath``: NaN and infinity must behave as they do in numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["safety_kernel"]

_F64_MAX = np.finfo(np.float64).max


@njit(cache=True, inline="always")
def _nan_to_num(x: float) -> float:
    """``np.nan_to_num`` of one float: NaN -> 0, +-inf -> +-max."""
    if x != x:
        return 0.0
    if x == math.inf:
        return _F64_MAX
    if x == -math.inf:
        return -_F64_MAX
    return x


@njit(cache=True, inline="always")
def _np_max(a: float, b: float) -> float:
    """``np.maximum``: NaN if either is NaN."""
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


@njit(cache=True, inline="always")
def _np_min(a: float, b: float) -> float:
    """``np.minimum``: NaN if either is NaN."""
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


@njit(cache=True)
def _fence(p: np.ndarray, v_in: np.ndarray, lo: np.ndarray, hi: np.ndarray, horizon_s: float,
           restore_m_s: float, v_out: np.ndarray, limited: np.ndarray, outside: np.ndarray) -> None:
    """``filters.fence_clamp`` with per-vehicle bounds, into ``v_out`` / ``limited`` / ``outside``."""
    n = p.shape[0]
    for i in range(n):
        lim = False
        out = False
        for a in range(3):
            s_hi = hi[i, a] - p[i, a]
            s_lo = p[i, a] - lo[i, a]
            v_max = _np_max(s_hi / horizon_s, -restore_m_s)
            v_min = _np_min(-s_lo / horizon_s, restore_m_s)
            if v_min > v_max:  # a box thinner than the restoring law allows: stay put in that axis
                v_max = 0.5 * (v_max + v_min)
                v_min = v_max
            x = v_in[i, a]
            y = _np_min(_np_max(x, v_min), v_max)  # np.clip
            v_out[i, a] = y
            if y != x:
                lim = True
            if s_hi < 0.0 or s_lo < 0.0:
                out = True
        limited[i] = lim
        outside[i] = out


@njit(cache=True)
def safety_kernel(p_rep: np.ndarray, v_cmd: np.ndarray, vel_meas: np.ndarray, has_meas: bool,
                  age_s: np.ndarray, has_age: bool, loss: np.ndarray, has_loss: bool,
                  commanded: np.ndarray, present: np.ndarray, lo_env: np.ndarray, hi_env: np.ndarray,
                  walls: np.ndarray, wall_margin_m: float, max_age_s: float, lag_s: float,
                  loss_time_s: float, max_loss: float, fence_horizon_s: float, restore_m_s: float,
                  target_sep_m: float, sep_horizon_s: float, guard_m: float, iterations: int,
                  max_h_m_s: float, max_v_m_s: float,
                  out: np.ndarray, fence_lim: np.ndarray, sep_lim: np.ndarray, spd_lim: np.ndarray,
                  outside: np.ndarray) -> float:
    """The layer of ``filters.apply_safety_reference`` (same parameters, flattened; ``walls`` is
    (W,5): north_m, north_min_m, north_max_m, gap_east_min_m, gap_east_max_m). Writes the
    setpoints and flags into the output arrays; returns the closest pair distance."""
    n = p_rep.shape[0]
    # dead reckoning: pos + vel * clip(age, 0, max_age)
    p = np.empty((n, 3))
    for i in range(n):
        if has_meas and has_age:
            a = age_s[i]
            if a != a:
                a = 0.0
            elif a == math.inf:
                a = max_age_s
            a = min(max(a, 0.0), max_age_s)
            for k in range(3):
                p[i, k] = p_rep[i, k] + _nan_to_num(vel_meas[i, k]) * a
        else:
            for k in range(3):
                p[i, k] = p_rep[i, k]
    # bounds: environment, then walls (per vehicle, on the dead-reckoned position)
    lo = np.empty((n, 3))
    hi = np.empty((n, 3))
    for i in range(n):
        w_lo = np.full(3, -math.inf)
        w_hi = np.full(3, math.inf)
        north = p[i, 0]
        east = p[i, 1]
        for w in range(walls.shape[0]):
            north_m, north_min, north_max = walls[w, 0], walls[w, 1], walls[w, 2]
            gap_lo = walls[w, 3] + wall_margin_m
            gap_hi = walls[w, 4] - wall_margin_m
            if gap_hi <= gap_lo:  # a gap narrower than twice the margin: treat the wall as solid
                gap_lo = 0.5 * (walls[w, 3] + walls[w, 4])
                gap_hi = gap_lo
            in_column = east > gap_lo and east < gap_hi
            south = north < north_m
            if not in_column and south:
                w_hi[0] = min(w_hi[0], north_min - wall_margin_m)
            if not in_column and not south:
                w_lo[0] = max(w_lo[0], north_max + wall_margin_m)
            if in_column and north > north_min - wall_margin_m and north < north_max + wall_margin_m:
                w_lo[1] = max(w_lo[1], gap_lo)
                w_hi[1] = min(w_hi[1], gap_hi)
        for k in range(3):
            lo[i, k] = max(lo_env[k], w_lo[k])
            hi[i, k] = min(hi_env[k], w_hi[k])
    v1 = np.empty((n, 3))
    fence1 = np.empty(n, dtype=np.bool_)
    _fence(p, v_cmd, lo, hi, fence_horizon_s, restore_m_s, v1, fence1, outside)

    # separation, on positions predicted ``lag_s`` ahead, pairs widened by their loss margins
    v = v1.copy()
    pres = np.empty(n, dtype=np.bool_)
    cmd = np.empty(n, dtype=np.bool_)
    n_present = 0
    for i in range(n):
        pres[i] = present[i]
        cmd[i] = commanded[i] and present[i]
        if pres[i]:
            n_present += 1
    limited = np.zeros(n, dtype=np.bool_)
    min_pair = math.inf
    if n >= 2 and n_present >= 2:
        q = np.empty((n, 3))
        for i in range(n):
            for k in range(3):
                q[i, k] = p[i, k] + _nan_to_num(vel_meas[i, k]) * lag_s if has_meas else p[i, k]
        margin = np.zeros(n)
        if has_meas and has_loss:
            for i in range(n):
                x = loss[i]
                x = 0.0 if x != x else x
                x = min(max(x, 0.0), max_loss)
                s2 = 0.0
                for k in range(3):
                    c = _nan_to_num(vel_meas[i, k])
                    s2 += c * c
                m = math.sqrt(s2) * loss_time_s * x / (1.0 - x)
                margin[i] = _nan_to_num(_np_max(m, 0.0))
        reach = guard_m + 2.0 * max(margin.max(), 0.0)
        reach2 = reach * reach
        # pairs within reach, row-major over i < j (as np.nonzero(np.triu(...)) lists them)
        count = 0
        for i in range(n):
            if not pres[i]:
                continue
            for j in range(i + 1, n):
                if not pres[j]:
                    continue
                dx = q[j, 0] - q[i, 0]
                dy = q[j, 1] - q[i, 1]
                dz = q[j, 2] - q[i, 2]
                d2 = dx * dx + dy * dy + dz * dz
                if d2 < min_pair:
                    min_pair = d2
                if d2 < reach2:
                    count += 1
        min_pair = math.sqrt(min_pair)
        if count:
            pi = np.empty(count, dtype=np.int64)
            pj = np.empty(count, dtype=np.int64)
            e = np.empty((count, 3))
            allowed = np.empty(count)
            share_i = np.empty(count)
            share_j = np.empty(count)
            c = 0
            for i in range(n):
                if not pres[i]:
                    continue
                for j in range(i + 1, n):
                    if not pres[j]:
                        continue
                    dx = q[j, 0] - q[i, 0]
                    dy = q[j, 1] - q[i, 1]
                    dz = q[j, 2] - q[i, 2]
                    if dx * dx + dy * dy + dz * dz >= reach2:
                        continue
                    dist = math.sqrt(dx * dx + dy * dy + dz * dz)
                    d = max(dist, 1e-6)
                    if dist < 1e-6:  # coincident: split along a fixed, index-dependent direction
                        ang = (i * 2.399963 + j) % (2 * math.pi)
                        e[c, 0], e[c, 1], e[c, 2] = math.cos(ang), math.sin(ang), 0.0
                    else:
                        e[c, 0], e[c, 1], e[c, 2] = dx / d, dy / d, dz / d
                    pi[c] = i
                    pj[c] = j
                    allowed[c] = (d - target_sep_m - margin[i] - margin[j]) / sep_horizon_s
                    ci, cj = cmd[i], cmd[j]
                    share_i[c] = 0.5 if ci and cj else (1.0 if ci else 0.0)
                    share_j[c] = 0.5 if ci and cj else (1.0 if cj else 0.0)
                    c += 1
            corr = np.empty((n, 3))
            excess = np.empty(count)
            for _ in range(iterations):
                any_excess = False
                for c in range(count):
                    i, j = pi[c], pj[c]
                    closing = ((v[i, 0] - v[j, 0]) * e[c, 0] + (v[i, 1] - v[j, 1]) * e[c, 1]
                               + (v[i, 2] - v[j, 2]) * e[c, 2])
                    x = _np_max(closing - allowed[c], 0.0)
                    excess[c] = x
                    if x > 1e-9:
                        any_excess = True
                if not any_excess:
                    break
                corr[:, :] = 0.0
                for c in range(count):  # Jacobi: every pair's correction from the same velocities
                    i, j = pi[c], pj[c]
                    for k in range(3):
                        corr[i, k] += -(share_i[c] * excess[c]) * e[c, k]
                        corr[j, k] += (share_j[c] * excess[c]) * e[c, k]
                for i in range(n):
                    changed = False
                    for k in range(3):
                        if abs(corr[i, k]) > 1e-12:
                            changed = True
                        v[i, k] = v[i, k] + corr[i, k]
                    if changed:
                        limited[i] = True

    v3 = np.empty((n, 3))
    fence2 = np.empty(n, dtype=np.bool_)
    outside2 = np.empty(n, dtype=np.bool_)
    _fence(p, v, lo, hi, fence_horizon_s, restore_m_s, v3, fence2, outside2)
    for i in range(n):
        # speed: horizontal norm and vertical magnitude clipped
        h = math.hypot(v3[i, 0], v3[i, 1])
        over = h > max_h_m_s
        if over:
            f = max_h_m_s / h
            v3[i, 0] *= f
            v3[i, 1] *= f
        vz = v3[i, 2]
        over_v = abs(vz) > max_v_m_s
        v3[i, 2] = _np_min(_np_max(vz, -max_v_m_s), max_v_m_s)
        if commanded[i]:  # vehicles we do not command keep their input untouched
            for k in range(3):
                out[i, k] = v3[i, k]
            fence_lim[i] = fence1[i] or fence2[i]
            sep_lim[i] = limited[i]
            spd_lim[i] = over or over_v
        else:
            for k in range(3):
                out[i, k] = v_cmd[i, k]
            fence_lim[i] = False
            sep_lim[i] = False
            spd_lim[i] = False
    return min_pair
