"""How long is d_i? The scale alpha*u_i is added to, with and without normalisation.

``swarmgcs bench desired`` (or ``python -m gcs.bench.desired [--n ...] [--steps S] [--seeds K]``)
flies free-space swarms (random starts in a ball, the
parameters of Couzin et al. 2002) in a milling and a parallel configuration, with
``normalise_desired`` True (unit d_i, Couzin 2002) and False (the seed's raw sums of eqs.
1-4), and prints over the second half of each run: the collective state reached (mean p_group,
m_group), the quantiles of |d_i| (unnormalised runs), and the autonomy share
|d_i| / (|d_i| + |alpha u_i|) an influence of |alpha u_i| = 1 and 5 would leave. docs/maths.md
quotes its table.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace

import numpy as np

from gcs.bench.phases import random_start
from gcs.swarm import couzin_directions, milling, polarisation, step
from gcs.types import CouzinParams, Environment

__all__ = ["measure"]

CONFIGS = {"milling": CouzinParams(dr_o=1.0, dr_a=14.0), "parallel": CouzinParams(dr_o=6.0, dr_a=14.0)}
PUSHES = (1.0, 5.0)  # |alpha u_i| in "one unit heading"


def measure(params: CouzinParams, n: int, steps: int, seed: int, radius_m: float = 5.0) -> dict[str, float]:
    """One run: p, m, |d_i| quantiles and the autonomy share at each push, second half."""
    rng = np.random.default_rng(seed)
    state = random_start(n, radius_m, rng)
    env = Environment()
    p_s, m_s, d_s = [], [], []
    for k in range(steps):
        result = step(state, params, env, rng)
        if k >= steps // 2 and k % 5 == 0:
            p_s.append(polarisation(result.state.heading_ned, None))
            m_s.append(milling(result.state.pos_ned, result.state.heading_ned, None))
            d_s.append(np.linalg.norm(result.desired_ned, axis=1))
        state = result.state
    d = np.concatenate(d_s)
    out = {"p": float(np.mean(p_s)), "m": float(np.mean(m_s)),
           **{f"d_q{q}": float(np.quantile(d, q / 100)) for q in (10, 50, 90)}}
    for push in PUSHES:
        out[f"share_{push:g}"] = float(np.mean(d / (d + push)))
    return out


def _raw_lengths(params: CouzinParams, n: int, steps: int, seed: int) -> np.ndarray:
    """|d_i| of the raw sums along the trajectory of the *normalised* model (same state)."""
    rng = np.random.default_rng(seed)
    state = random_start(n, 5.0, rng)
    raw = replace(params, normalise_desired=False)
    lengths = []
    for k in range(steps):
        if k >= steps // 2 and k % 5 == 0:
            lengths.append(np.linalg.norm(couzin_directions(state.pos_ned, state.heading_ned, None, raw), axis=1))
        state = step(state, params, Environment(), rng).state
    return np.concatenate(lengths)


QUICK_ARGV = ["--n", "16", "--steps", "600", "--seeds", "1"]  # swarmgcs bench desired --quick


def main(quick: bool = False, argv: list[str] | None = None) -> int:
    """The table (``argv``: this module's own options; ``quick``: one small run of each)."""
    ap = argparse.ArgumentParser(prog="python -m gcs.bench.desired", description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[16, 100])
    ap.add_argument("--steps", type=int, default=3000, help="steps per run (tau = 0.1 s)")
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args(argv if argv is not None else QUICK_ARGV if quick else [])
    t0 = time.perf_counter()
    print("| N | zones | d_i | p_group | m_group | \\|d_i\\| p10 / p50 / p90 | "
          "share at \\|αu\\| = 1 | share at \\|αu\\| = 5 |")
    print("|---:|---|---|---:|---:|---|---:|---:|")
    for n in args.n:
        for name, base in CONFIGS.items():
            for normalise in (True, False):
                params = replace(base, normalise_desired=normalise)
                runs = [measure(params, n, args.steps, seed) for seed in range(args.seeds)]
                med = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
                label = "unit (Couzin 2002)" if normalise else "raw sums (seed)"
                print(f"| {n} | {name} | {label} | {med['p']:.2f} | {med['m']:.2f} | "
                      f"{med['d_q10']:.2f} / {med['d_q50']:.2f} / {med['d_q90']:.2f} | "
                      f"{med['share_1']:.2f} | {med['share_5']:.2f} |")
            raw = _raw_lengths(base, n, args.steps, 0)
            print(f"|   | {name} | raw length along the unit model's run (seed 0) | | | "
                  f"{np.quantile(raw, 0.1):.2f} / {np.median(raw):.2f} / {np.quantile(raw, 0.9):.2f} | "
                  f"{np.mean(raw / (raw + 1)):.2f} | {np.mean(raw / (raw + 5)):.2f} |")
    print(f"({time.perf_counter() - t0:.0f} s; medians over seeds 0..{args.seeds - 1}, second half of "
          f"{args.steps} steps)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(argv=sys.argv[1:]))
