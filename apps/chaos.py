"""``swarmgcs chaos``: run the fault suite and print its figures as a table.

    swarmgcs chaos [--faults loss_0,loss_20,...] [--count 16] [--model f450|point]
                   [--speed-factor K] [--fly-s S] [--seeds 11,12,...] [--no-prediction]
                   [--f450] [--json FILE]

Each fault flies its own fleet on its own ports (a port block held while it flies; see
``px4_contract.port_blocks``), once per seed of the wire faults' random draws. ``--f450``
adds one baseline flight of JSBSim F450s at speed factor 1. Exit status 0 when every fault met
its criterion, 1 otherwise, 2 on bad arguments.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import sys
import tempfile
from pathlib import Path

from gcs.chaos.runner import FAULTS, FaultOutcome, Rig, run_fault
from gcs.loop.link_options import add_link_arguments, link_options

# the suite flies the design card's vehicle; 16 F450s and the GCS hold 3x on their own clocks on a
# quiet 2-core box (docs/vehicles.md). The tests (tests/chaos) use Rig()'s point model at 4x.
DEFAULT_MODEL = "f450"
DEFAULT_SPEED = {"f450": 3.0, "point": 4.0}

COLUMNS = ("fault", "model", "n", "K", "flown_s", "unaccounted", "sep_breaches", "min_sep_m", "fence_exits",
           "not_safe", "ok", "wall_s")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--faults", default=",".join(FAULTS), help="comma-separated: " + ", ".join(FAULTS))
    parser.add_argument("--count", type=int, default=16, help="vehicles per flight (default 16)")
    parser.add_argument("--model", choices=("point", "f450"), default=DEFAULT_MODEL,
                        help=f"vehicle model (default {DEFAULT_MODEL}; point: the cheap point-mass stand-in "
                             "the tests fly)")
    parser.add_argument("--speed-factor", type=float, default=None,
                        help="simulated time per wall time, vehicles and GCS, each on its own clock "
                             f"(default {DEFAULT_SPEED['f450']:g} for f450, {DEFAULT_SPEED['point']:g} for point)")
    parser.add_argument("--fly-s", type=float, default=20.0, help="simulated seconds of each fault phase")
    parser.add_argument("--seeds", default="11", help="comma-separated seeds of the wire faults' draws: each "
                        "fault flies once per seed (default 11)")
    parser.add_argument("--no-prediction", action="store_true",
                        help="the safety layer without dead reckoning or loss margin (for comparison, F8)")
    parser.add_argument("--f450", action="store_true", help="add a loss_0 flight of F450s at speed factor 1")
    parser.add_argument("--json", type=Path, default=None, help="also write the outcomes as JSON here")
    add_link_arguments(parser)


def table(outcomes: list[FaultOutcome]) -> str:
    rows = [o.row() for o in outcomes]
    head = "| " + " | ".join(COLUMNS) + " | notes |"
    sep = "|" + "---|" * (len(COLUMNS) + 1)
    lines = [head, sep]
    for r in rows:
        notes = "; ".join(f"{k}={v}" for k, v in r["extra"].items()) + (f" ERROR {r['error']}" if r["error"] else "")
        lines.append("| " + " | ".join(str(r[c]) for c in COLUMNS) + f" | {notes} |")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    names = [x.strip() for x in args.faults.split(",") if x.strip()]
    unknown = [x for x in names if x not in FAULTS]
    if unknown:
        print(f"swarmgcs chaos: --faults: unknown fault {unknown[0]!r} (known: {', '.join(FAULTS)})", file=sys.stderr)
        return 2
    if args.speed_factor is None:
        args.speed_factor = DEFAULT_SPEED[args.model]
    if not 2 <= args.count <= 64 or not 0.1 <= args.speed_factor <= 20 or args.fly_s <= 0:
        print("swarmgcs chaos: --count must be 2..64, --speed-factor 0.1..20, --fly-s > 0", file=sys.stderr)
        return 2
    try:
        seeds = [int(x) for x in args.seeds.split(",") if x.strip()]
    except ValueError:
        seeds = []
    if not seeds or any(x < 0 for x in seeds):
        print(f"swarmgcs chaos: --seeds: expected comma-separated integers >= 0, got {args.seeds!r}", file=sys.stderr)
        return 2
    try:
        link = link_options(args)
    except ValueError as exc:
        print(f"swarmgcs chaos: {exc}", file=sys.stderr)
        return 2
    plan = [(name, Rig(n=args.count, model=args.model, speed_factor=args.speed_factor, fly_s=args.fly_s, seed=seed,
                       prediction=not args.no_prediction, link=link))
            for name in names for seed in seeds]
    if args.f450:
        plan.append(("loss_0", Rig(n=args.count, model="f450", speed_factor=1.0, fly_s=args.fly_s, link=link)))
    outcomes: list[FaultOutcome] = []
    for name, r in plan:
        o = asyncio.run(run_fault(name, r))
        outcomes.append(o)
        print(f"{name} ({r.model} x{r.n}, K={r.speed_factor}, seed {r.seed}): {'ok' if o.ok else 'FAILED'} in {o.wall_s:.0f} s"
              + (f" ({o.error})" if o.error else ""), file=sys.stderr, flush=True)
    print(table(outcomes))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=args.json.parent, prefix=".chaos-")
        with os.fdopen(fd, "w") as fh:
            json.dump([o.row() for o in outcomes], fh, indent=1, default=str)
        os.replace(tmp, args.json)
    return 0 if all(o.ok for o in outcomes) else 1
