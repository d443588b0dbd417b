"""A plain all-pairs numpy version of ``couzin_directions``: the benchmark's baseline and the
tests' independent oracle. Same rules, written the obvious vectorised way (rows in blocks so
that N = 10 000 fits in memory); not used by the model itself.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.types import CouzinParams

__all__ = ["couzin_directions_numpy", "step_numpy", "turn_numpy"]


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = n > 1e-12
    return np.divide(v, n, out=np.zeros_like(v), where=ok), ok[..., 0]


def couzin_directions_numpy(
    pos_ned: np.ndarray, heading_ned: np.ndarray, active: np.ndarray | None, params: CouzinParams,
    block: int = 256,
) -> np.ndarray:
    pos = np.asarray(pos_ned, dtype=float)
    head, _ = _unit(np.asarray(heading_ned, dtype=float))
    n = len(pos)
    act = np.ones(n, bool) if active is None else np.broadcast_to(np.asarray(active, bool), (n,))
    out = head.copy()
    idx = np.flatnonzero(act)
    P, H = pos[idx], head[idx]
    cos_half = math.cos(math.radians(params.fov_deg) / 2.0)
    for lo in range(0, len(idx), block):
        rows = slice(lo, lo + block)
        D = P[None, :, :] - P[rows, None, :]  # x_j - x_i, (b, m, 3)
        d2 = np.einsum("bmk,bmk->bm", D, D)
        dist = np.sqrt(d2)
        with np.errstate(invalid="ignore", divide="ignore"):
            U = D / dist[..., None]
        valid = (d2 > 0) & (d2 < params.r_a**2)
        if params.fov_deg < 360.0:
            valid &= np.einsum("bk,bmk->bm", H[rows], U) >= cos_half
        U = np.where(valid[..., None], U, 0.0)
        rep = valid & (d2 < params.r_r**2)
        ori = valid & ~rep & (d2 < params.r_o**2)
        att = valid & ~rep & ~ori
        n_r, n_o, n_a = rep.sum(1), ori.sum(1), att.sum(1)
        d_r = -np.einsum("bm,bmk->bk", rep.astype(float), U)
        d_o = ori.astype(float) @ H
        if params.include_self_in_orientation:
            d_o = d_o + H[rows] * (n_o > 0)[:, None]
        d_a = np.einsum("bm,bmk->bk", att.astype(float), U)
        both = 0.5 * (_unit(d_o)[0] + _unit(d_a)[0]) if params.normalise_desired else 0.5 * (d_o + d_a)
        d = np.where((n_r > 0)[:, None], d_r,
            np.where(((n_o > 0) & (n_a > 0))[:, None], both,
            np.where((n_o > 0)[:, None], d_o,
            np.where((n_a > 0)[:, None], d_a, H[rows]))))
        u, ok = _unit(d)
        out[idx[rows]] = np.where(ok[:, None], u if params.normalise_desired else d, H[rows])
    return out


def turn_numpy(heading: np.ndarray, desired: np.ndarray, params: CouzinParams,
               rng: np.random.Generator) -> np.ndarray:
    """Unit headings turned toward ``desired`` by at most theta*tau, with the wrapped-Gaussian
    noise on the desired direction first (Couzin 2002's order; ``params.noise_order``
    "after_turn" deflects the turned heading instead). One (N,3) normal block per call."""
    h, _ = _unit(heading)
    d, ok_d = _unit(desired)
    d = np.where(ok_d[:, None], d, h)
    z = rng.standard_normal((len(h), 3)) if params.noise_sd_rad > 0 else None

    def deflect(v: np.ndarray) -> np.ndarray:
        a = params.noise_sd_rad * z[:, 0]
        helper = np.where((np.abs(v[:, 2]) < 0.9)[:, None], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
        e1, _ = _unit(np.cross(v, helper))
        e2 = np.cross(v, e1)
        w, _ = _unit(z[:, 1:2] * e1 + z[:, 2:3] * e2)
        return np.cos(a)[:, None] * v + np.sin(a)[:, None] * w

    before = params.noise_order == "before_turn"
    if z is not None and before:
        d = deflect(d)
    c = np.clip(np.einsum("nk,nk->n", h, d), -1.0, 1.0)
    e, ok = _unit(d - c[:, None] * h)
    mt = params.max_turn_rad
    turned = np.cos(mt) * h + np.sin(mt) * e
    new = np.where((c >= np.cos(mt))[:, None] | ~ok[:, None], d, turned)
    if z is not None and not before:
        new = deflect(new)
    return _unit(new)[0]


def step_numpy(pos: np.ndarray, heading: np.ndarray, params: CouzinParams,
               rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One free-space step the plain numpy way (the benchmark's baseline): all-pairs zones,
    turn toward d by at most theta*tau with the wrapped-Gaussian noise, move. All agents active."""
    d = couzin_directions_numpy(pos, heading, None, params)
    new = turn_numpy(heading, d, params, rng)
    return pos + params.speed_m_s * params.tau_s * new, new
