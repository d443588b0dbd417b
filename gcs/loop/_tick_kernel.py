"""The tick's maths in one compiled call: influence, the Couzin step, autonomy, safety, yaw and
the snapshot's metrics (polarisation, milling, nearest neighbour).

``compute_tick`` (tick.py) and the ``gcs.swarm`` metric functions are the definition; this is
the same sequence of operations on the same kernels (``gcs.swarm._kernels``,
``gcs.swarm._obstacle_kernels``, ``gcs.safety._kernel``), called from one numba function so
that a tick pays for one call instead of several dozen small numpy and Python calls, each of
which costs several times more in flight (cold caches after a 50 ms sleep) than back to back
(docs/loop.md, "Loop cost"). Pure maths: it imports no I/O. ``tests/unit/test_tick_kernel.py``
checks that it equals the unfused functions on random fleets.

The one difference in floating point: the influence law's small matrix products are written
out as loops here, where numpy hands them to BLAS, so ``u`` may differ from
``influence_field`` in its last bits (the property test allows 1e-12).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from gcs.safety._kernel import _nan_to_num, safety_kernel
from gcs.swarm._kernels import autonomy_sum, couzin_allpairs, couzin_celllist, nearest_distances, order_sums, turn, unit_rows
from gcs.swarm._kernels.walls import obstacle_repulsion, shed_into_faces

__all__ = ["HAND_COLS", "tick_kernel"]

# one row per hand: weight (0: contributes nothing), pos_ned (3), vel_ned (3), unit normal_ned (3)
HAND_COLS = 10


@njit(cache=True)
def _stroke(x, length):
    """(l tanh(x / l), |x| > l); (x, False) without a stroke (length NaN)."""
    if length != length:
        return x, False
    return length * math.tanh(x / length), abs(x) > length


@njit(cache=True)
def _influence(pos, vel, members, hands, B, K, sign, alpha, u_max, stroke_m, stroke_v, damp_centroid, u, bound):
    """u = where(members, limit(sum over hands of s w (B f_B(n.(v - v_c)) n + K f_K(n.(x - x_c)) n)), 0)
    and the bound flags (``gcs.influence.influence_terms``)."""
    n = pos.shape[0]
    for i in range(n):
        u[i, 0] = 0.0
        u[i, 1] = 0.0
        u[i, 2] = 0.0
        bound[i] = False
    mvx = mvy = mvz = 0.0
    if damp_centroid:  # the members' mean velocity, summed as ndarray.mean sums it
        cnt = 0
        for i in range(n):
            if members[i]:
                mvx += vel[i, 0]
                mvy += vel[i, 1]
                mvz += vel[i, 2]
                cnt += 1
        if cnt > 0:
            mvx /= cnt
            mvy /= cnt
            mvz /= cnt
    for h in range(hands.shape[0]):
        w = hands[h, 0]
        if w == 0.0:
            continue
        nx, ny, nz = hands[h, 7], hands[h, 8], hands[h, 9]
        f = sign * w
        for i in range(n):
            off = (pos[i, 0] - hands[h, 1]) * nx + (pos[i, 1] - hands[h, 2]) * ny + (pos[i, 2] - hands[h, 3]) * nz
            if damp_centroid:
                rel = (mvx - hands[h, 4]) * nx + (mvy - hands[h, 5]) * ny + (mvz - hands[h, 6]) * nz
            else:
                rel = (vel[i, 0] - hands[h, 4]) * nx + (vel[i, 1] - hands[h, 5]) * ny + (vel[i, 2] - hands[h, 6]) * nz
            off, b_off = _stroke(off, stroke_m)
            rel, b_rel = _stroke(rel, stroke_v)
            if b_off or b_rel:
                bound[i] = True
            for k in range(3):
                damping = rel * nx * B[k, 0] + rel * ny * B[k, 1] + rel * nz * B[k, 2]
                stiffness = off * nx * K[k, 0] + off * ny * K[k, 1] + off * nz * K[k, 2]
                u[i, k] += f * (damping + stiffness)
    for i in range(n):
        if u_max == u_max and alpha != 0.0:  # limit_influence
            norm = alpha * math.sqrt(u[i, 0] * u[i, 0] + u[i, 1] * u[i, 1] + u[i, 2] * u[i, 2])
            scale = min(1.0, u_max / max(norm, 1e-300))
            if scale < 1.0:
                bound[i] = True
            for k in range(3):
                u[i, k] = u[i, k] * scale
        if not members[i]:
            bound[i] = False
            for k in range(3):
                u[i, k] = 0.0


@njit(cache=True)
def _turn_cosines(head, turned, alone, members, eps, out):
    """``gcs.swarm.model.turn_cosines``: cos between the two heading changes, NaN where either
    is shorter than eps or the agent is not a member."""
    for i in range(head.shape[0]):
        out[i] = math.nan
        if not members[i]:
            continue
        hx, hy, hz = head[i, 0], head[i, 1], head[i, 2]
        hn = math.sqrt(hx * hx + hy * hy + hz * hz)
        ax = turned[i, 0] - hx / hn
        ay = turned[i, 1] - hy / hn
        az = turned[i, 2] - hz / hn
        bx = alone[i, 0] - hx / hn
        by = alone[i, 1] - hy / hn
        bz = alone[i, 2] - hz / hn
        na = math.sqrt(ax * ax + ay * ay + az * az)
        nb = math.sqrt(bx * bx + by * by + bz * bz)
        if na >= eps and nb >= eps:
            out[i] = min(1.0, max(-1.0, (ax * bx + ay * by + az * bz) / (na * nb)))


@njit(cache=True)
def tick_kernel(pos_raw, vel_raw, present, members_loop, heading_in, yaw_in,
                has_pair, hands, B, K, sign, alpha, u_max, stroke_m, stroke_v, damp_centroid, gate_repulsion,
                rr2, ro2, ra2, cos_half, see_all, include_self, normalise, use_celllist,
                planes, boxes, radius_m, wall_margin_m_model, max_turn, noise,
                noise_sd, noise_first, speed, turn_eps,
                age_s, has_age, loss, has_loss, lo_env, hi_env, walls, wall_margin_m, max_age_s, lag_s,
                loss_time_s, max_loss, fence_horizon_s, restore_m_s, target_sep_m, sep_horizon_s, guard_m,
                iterations, max_h_m_s, max_v_m_s, max_yaw_step,
                heading_out, u, desired, alpha_u, steered, vel_cmd, safe_vel, vel_sp, yaw_out,
                fence_lim, sep_lim, spd_lim, outside, bound, counts, repelled, turn_cos, metrics):
    """Writes the outputs; ``metrics`` (6,) = autonomy share, closest pair (safety), p_group,
    m_group, nearest-neighbour minimum (present vehicles, inf if fewer than two), members."""
    n = pos_raw.shape[0]
    pos = np.empty((n, 3))  # where(isfinite, pos, 0) (the law's view)
    vel = np.empty((n, 3))
    pos_m = np.empty((n, 3))  # nan_to_num(pos) (the metrics' view)
    head = np.empty((n, 3))  # finite unit headings (SwarmState normalises them)
    members = np.empty(n, dtype=np.bool_)
    n_members = 0
    n_loop = 0
    n_present = 0
    for i in range(n):
        members[i] = members_loop[i] and present[i]
        n_members += 1 if members[i] else 0
        n_loop += 1 if members_loop[i] else 0
        n_present += 1 if present[i] else 0
        for k in range(3):
            x = pos_raw[i, k]
            pos[i, k] = x if math.isfinite(x) else 0.0
            pos_m[i, k] = _nan_to_num(x)
            y = vel_raw[i, k]
            vel[i, k] = y if math.isfinite(y) else 0.0
        hx, hy, hz = heading_in[i, 0], heading_in[i, 1], heading_in[i, 2]
        hn = math.sqrt(hx * hx + hy * hy + hz * hz)
        if not (math.isfinite(hx) and math.isfinite(hy) and math.isfinite(hz)) or hn < 1e-9:
            hx, hy, hz = 1.0, 0.0, 0.0
            hn = 1.0
        heading_out[i, 0] = hx  # the heading kept when nobody steps (compute_tick's, not normalised)
        heading_out[i, 1] = hy
        heading_out[i, 2] = hz
        head[i, 0] = hx / hn
        head[i, 1] = hy / hn
        head[i, 2] = hz / hn
    if has_pair:
        _influence(pos, vel, members, hands, B, K, sign, alpha, u_max, stroke_m, stroke_v, damp_centroid, u, bound)
    else:
        u[:, :] = 0.0
        bound[:] = False
    autonomy = math.nan
    for i in range(n):
        turn_cos[i] = math.nan
        repelled[i] = False
        for k in range(3):
            counts[i, k] = 0
    if n_members > 0:
        if use_celllist:
            couzin_celllist(pos, head, members, rr2, ro2, ra2, cos_half, see_all, include_self, normalise, 0.0, boxes,
                            desired, counts)
        else:
            couzin_allpairs(pos, head, members, rr2, ro2, ra2, cos_half, see_all, include_self, normalise, 0.0, boxes,
                            desired, counts)
        obstacles = boxes.shape[0] > 0 or planes.shape[0] > 0
        if obstacles:
            obstacle_repulsion(pos, head, members, boxes, planes, radius_m, wall_margin_m_model, normalise, desired,
                               repelled)
        influenced = desired
        influencing = has_pair and alpha != 0.0
        if influencing:
            influenced = np.empty((n, 3))
            for i in range(n):
                gated = (gate_repulsion and counts[i, 0] > 0) or repelled[i]
                for k in range(3):
                    alpha_u[i, k] = 0.0 if gated else alpha * u[i, k]
            if obstacles:
                shed_into_faces(pos, members, boxes, planes, radius_m + wall_margin_m_model, alpha_u)
            for i in range(n):
                for k in range(3):
                    influenced[i, k] = desired[i, k] + alpha_u[i, k]
        else:
            alpha_u[:, :] = 0.0
        unit_rows(influenced, head, steered)
        turn(head, steered, members, max_turn, noise, noise_sd, noise_first, heading_out)
        if influencing:  # the same agents from the same state and noise draw, without the operator
            alone_dir = np.empty((n, 3))
            alone = np.empty((n, 3))
            unit_rows(desired, head, alone_dir)
            turn(head, alone_dir, members, max_turn, noise, noise_sd, noise_first, alone)
            _turn_cosines(head, heading_out, alone, members, turn_eps, turn_cos)
        for i in range(n):  # the new SwarmState normalises its headings once more (the last bit can move)
            hn = math.sqrt(heading_out[i, 0] * heading_out[i, 0] + heading_out[i, 1] * heading_out[i, 1]
                           + heading_out[i, 2] * heading_out[i, 2])
            for k in range(3):
                heading_out[i, k] = heading_out[i, k] / hn
        total, cnt = autonomy_sum(desired, alpha_u, members)
        if cnt:
            autonomy = total / cnt
    else:
        desired[:, :] = 0.0
        steered[:, :] = 0.0
        alpha_u[:, :] = 0.0
    for i in range(n):
        for k in range(3):
            vel_cmd[i, k] = heading_out[i, k] * speed if members[i] else 0.0
    min_pair = safety_kernel(pos, vel_cmd, vel, True, age_s, has_age, loss, has_loss, members, present, lo_env,
                             hi_env, walls, wall_margin_m, max_age_s, lag_s, loss_time_s, max_loss, fence_horizon_s,
                             restore_m_s, target_sep_m, sep_horizon_s, guard_m, iterations, max_h_m_s, max_v_m_s,
                             safe_vel, fence_lim, sep_lim, spd_lim, outside)
    for i in range(n):
        for k in range(3):
            vel_sp[i, k] = safe_vel[i, k] if members[i] else 0.0
        yaw_prev = _nan_to_num(yaw_in[i])
        want = yaw_prev
        if math.hypot(vel_sp[i, 0], vel_sp[i, 1]) > 0.5:
            want = math.atan2(vel_sp[i, 1], vel_sp[i, 0])
        step = (want - yaw_prev + np.pi) % (2 * np.pi) - np.pi  # shortest way round
        step = min(max(step, -max_yaw_step), max_yaw_step)
        yaw_out[i] = (yaw_prev + step + np.pi) % (2 * np.pi) - np.pi
    metrics[0] = autonomy
    metrics[1] = min_pair
    sums = np.empty(8)
    order_sums(pos_m, heading_out, members_loop, sums)
    metrics[2] = sums[1] if n_loop > 0 else math.nan
    metrics[3] = sums[2] if n_loop > 1 else math.nan
    nn_min = math.inf
    if n_present > 1:
        idx = np.flatnonzero(present)
        nn = nearest_distances(pos_m, idx, 0.0)
        for k in range(nn.shape[0]):
            if nn[k] < nn_min:
                nn_min = nn[k]
    metrics[4] = nn_min
    metrics[5] = n_loop


@njit(cache=True)
def select_rows(rows, out_t, in_set_t, heading_t, heading_known_t, yaw_t, yaw_known_t, link_ok, aligned, duplicate,
                telemetry_ok, has_telemetry_ok, custom_mode, offboard_mode, streaming, pos, attitude,
                out_now, in_set, eligible, members, present, heading, yaw):
    """The runner's per-vehicle selection for the Fleet rows (``rows`` = sysids) in one pass:
    excluded by the operator, in the swarm set and not excluded, eligible (healthy, in OFFBOARD,
    streamed), members, present (aligned, a finite position, not a duplicate), the model
    heading and the last yaw setpoint (else the vehicle's yaw) of each. Returns how many rows
    have no model heading yet (joining: the caller sets theirs and gathers the headings again)."""
    joining = 0
    for t in range(rows.shape[0]):
        s = rows[t]
        out_now[t] = out_t[s]
        in_set[t] = in_set_t[s] and not out_t[s]
        healthy = link_ok[t] and aligned[t] and not duplicate[t]
        if has_telemetry_ok:
            healthy = healthy and telemetry_ok[t]
        eligible[t] = healthy and custom_mode[t] == offboard_mode and streaming[t]
        members[t] = in_set[t] and eligible[t]
        present[t] = (aligned[t] and math.isfinite(pos[t, 0]) and math.isfinite(pos[t, 1])
                      and math.isfinite(pos[t, 2]) and not duplicate[t])
        for k in range(3):
            heading[t, k] = heading_t[s, k]
        yaw[t] = yaw_t[s] if yaw_known_t[s] else attitude[t, 2]
        if not heading_known_t[s]:
            joining += 1
    return joining
