"""Turning toward the desired direction with angular noise, and the move (Couzin 2002)."""

from __future__ import annotations

import math

from numba import njit

from gcs.swarm._kernels.arrays import _TINY, _norm3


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
