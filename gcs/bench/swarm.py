"""``swarmgcs bench swarm``: time per step of gcs.swarm against a plain all-pairs numpy step.

Both run in the same process on the same starting swarm (agents uniform in a ball at
``DENSITY`` agents/m^3, random headings, free space) and advance consecutive steps; the
figure is the median over the steps timed. Zones: "paper" r_r=1, dr_o=2, dr_a=14 (the
CouzinParams defaults, inside the range Couzin et al. 2002 explore: dr_o in 0..15, dr_a
in 0..15) and "small" r_r=1, dr_o=1, dr_a=2 (a dense swarm's local view).

``step_ckdtree`` is the plain scipy cKDTree reference step that ``swarmgcs bench swarm`` sets
beside the runner (``scenarios.bench``, which runs this benchmark first: the runner lives in
``scenarios``, and ``gcs`` never imports it). scipy is a dev dependency.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from gcs.swarm import step
from gcs.swarm.reference import step_numpy, turn_numpy
from gcs.types import CouzinParams, Environment, SwarmState

__all__ = ["DENSITY", "ZONES", "main", "step_ckdtree"]

DENSITY = 0.1  # agents per m^3 (mean spacing about 2.2 m)
SIZES = (16, 100, 1000, 10_000)
ZONES = {"paper": CouzinParams(r_r=1.0, dr_o=2.0, dr_a=14.0), "small": CouzinParams(r_r=1.0, dr_o=1.0, dr_a=2.0)}
TARGETS = {(16, "paper"): 5000.0, (16, "small"): 5000.0, (10_000, "small"): 50.0}  # steps/s, one core


def _start(n: int, seed: int) -> SwarmState:
    rng = np.random.default_rng(seed)
    radius = (3.0 * n / (4.0 * np.pi * DENSITY)) ** (1.0 / 3.0)
    v = rng.standard_normal((n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    pos = v * (radius * rng.random(n) ** (1.0 / 3.0))[:, None]
    return SwarmState(pos, rng.standard_normal((n, 3)), np.ones(n, dtype=bool))


def _median_ours(state: SwarmState, params: CouzinParams, steps: int, budget_s: float) -> tuple[float, float, int]:
    """(median wall s, median process-CPU s, steps timed) per step."""
    env = Environment()
    rng = np.random.default_rng(1)
    state = step(state, params, env, rng).state  # warm-up (compiled or loaded from cache)
    wall, cpu = [], []
    t_end = time.perf_counter() + budget_s
    while len(wall) < steps and (len(wall) < 3 or time.perf_counter() < t_end):
        t0, c0 = time.perf_counter(), time.process_time()
        state = step(state, params, env, rng).state
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.median(cpu)), len(wall)


def _median_numpy(state: SwarmState, params: CouzinParams, steps: int, budget_s: float) -> tuple[float, int]:
    rng = np.random.default_rng(1)
    pos, head = np.array(state.pos_ned), np.array(state.heading_ned)
    times = []
    t_end = time.perf_counter() + budget_s
    while len(times) < steps and (len(times) < 2 or time.perf_counter() < t_end):
        t0 = time.perf_counter()
        pos, head = step_numpy(pos, head, params, rng)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), len(times)


def step_ckdtree(pos: np.ndarray, heading: np.ndarray, params: CouzinParams,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One free-space step with the neighbours from a scipy cKDTree (``query_pairs`` within
    r_a), the zone sums by ``np.bincount``, eq. (4) with unit d_i, then the numpy turn and
    noise of ``gcs.swarm.reference``: what a careful plain-Python implementation does."""
    from scipy.spatial import cKDTree

    n = len(pos)
    h = heading / np.linalg.norm(heading, axis=1, keepdims=True)
    pairs = cKDTree(pos).query_pairs(params.r_a, output_type="ndarray")
    i, j = np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])
    x = pos[j] - pos[i]
    dist = np.linalg.norm(x, axis=1)
    keep = dist > 0
    i, j, x, dist = i[keep], j[keep], x[keep], dist[keep]
    x /= dist[:, None]
    if params.fov_deg < 360.0:
        seen = np.einsum("pk,pk->p", h[i], x) >= np.cos(np.radians(params.fov_deg) / 2.0)
        i, j, x, dist = i[seen], j[seen], x[seen], dist[seen]
    zone = np.where(dist < params.r_r, 0, np.where(dist < params.r_o, 1, 2))

    def zsum(z: int, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sel = zone == z
        count = np.bincount(i[sel], minlength=n)
        total = np.stack([np.bincount(i[sel], weights=v[sel, k], minlength=n) for k in range(3)], axis=1)
        return count, total

    n_r, d_r = zsum(0, -x)
    n_o, d_o = zsum(1, h[j])
    n_a, d_a = zsum(2, x)
    if params.include_self_in_orientation:
        d_o = d_o + h * (n_o > 0)[:, None]

    def unit(v: np.ndarray) -> np.ndarray:
        norm = np.linalg.norm(v, axis=1, keepdims=True)
        return np.divide(v, norm, out=np.zeros_like(v), where=norm > 1e-12)

    both = 0.5 * (unit(d_o) + unit(d_a))
    d = np.where((n_r > 0)[:, None], d_r, np.where(((n_o > 0) & (n_a > 0))[:, None], both,
                 np.where((n_o > 0)[:, None], d_o, np.where((n_a > 0)[:, None], d_a, h))))
    new = turn_numpy(h, d, params, rng)
    return pos + params.speed_m_s * params.tau_s * new, new


def cold_compile_s() -> float:
    """Seconds for a fresh process to import gcs.swarm and run every kernel once with an
    empty numba cache (what CI pays on its first run)."""
    code = (
        "import numpy as np\n"
        "from gcs.swarm import step, couzin_directions, count_groups, nearest_neighbour_distances, safety_events\n"
        "from gcs.types import CouzinParams, Environment, SwarmState, Wall\n"
        "rng = np.random.default_rng(0); p = rng.normal(size=(300, 3)) * 5\n"
        "s = SwarmState(p, rng.normal(size=(300, 3)), True)\n"
        "env = Environment(ground=True, walls=(Wall(10.0),))\n"
        "step(s, CouzinParams(), env, rng)\n"
        "couzin_directions(p, p, None, CouzinParams(), 'celllist')\n"
        "count_groups(p, None, 17.0); nearest_neighbour_distances(p, None); safety_events(p, None, env)\n"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, env=env)
        return time.perf_counter() - t0


def main(quick: bool = False) -> int:
    t_start = time.perf_counter()
    print(f"gcs.swarm step vs plain all-pairs numpy step; free space, uniform ball at {DENSITY} agents/m^3; "
          f"{'quick' if quick else 'full'} run; medians per step")
    print(f"{'N':>6} {'zones':>6} {'ours ms':>10} {'ours steps/s':>13} {'(cpu)':>8} {'numpy ms':>10} {'ratio':>8}"
          "  n(ours/numpy)  target (steps/s, wall or cpu)")
    misses = []
    for zone, params in ZONES.items():
        for n in SIZES:
            state = _start(n, seed=n)
            ours_steps = 200 if quick else 2000
            ours_budget = 1.0 if quick else 5.0
            t_ours, c_ours, k_ours = _median_ours(state, params, ours_steps, ours_budget)
            if quick and n >= 10_000:  # one numpy step here takes ~15 s: full run only
                t_np, k_np = float("nan"), 0
            else:
                np_steps = 5 if quick else (2 if n >= 10_000 else 50)
                t_np, k_np = _median_numpy(state, params, np_steps, 0.5 if quick else 5.0)
            rate = 1.0 / t_ours
            cpu_rate = 1.0 / c_ours if c_ours > 0 else float("inf")
            target = TARGETS.get((n, zone))
            mark = ""
            if target is not None:
                ok = max(rate, cpu_rate) >= target
                mark = f">= {target:g} {'ok' if ok else 'MISSED'}"
                if not ok:
                    misses.append((n, zone))
            print(f"{n:>6} {zone:>6} {t_ours * 1e3:>10.3f} {rate:>13.0f} {cpu_rate:>8.0f} {t_np * 1e3:>10.3f} "
                  f"{t_np / t_ours:>7.1f}x  {k_ours}/{k_np}  {mark}")
    if not quick:
        print(f"cold numba compile (fresh cache, new process): {cold_compile_s():.1f} s")
    print(f"({time.perf_counter() - t_start:.1f} s; ms = median wall clock per step, (cpu) = steps/s from the "
          "median process CPU time, which a shared machine disturbs less; ratio = numpy / ours, wall)")
    if quick:
        print("(quick: the numpy baseline at N=10000 is skipped; run without --quick for it)")
    if misses:
        print(f"targets missed: {misses}")
    return 0
