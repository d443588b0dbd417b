"""``swarmgcs sweep SWEEP.toml --out DIR [--scheduler local|tcp://HOST:PORT]``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gcs.logs import run_log


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sweep", type=Path, help="sweep file (see docs/scenarios.md, 'Sweeps')")
    parser.add_argument("--out", type=Path, required=True, help="sweep directory (resumed if it exists)")
    parser.add_argument("--scheduler", default="local",
                        help="'local' (processes on this machine) or a Dask scheduler address tcp://HOST:PORT")
    parser.add_argument("--workers", type=int, help="local: number of worker processes (default: cores)")


def run(args: argparse.Namespace) -> int:
    from scenarios.sweep import SweepError, load_sweep, run_sweep

    if args.scheduler != "local" and not args.scheduler.startswith(("tcp://", "tls://", "inproc://")):
        print(f"swarmgcs sweep: --scheduler: expected 'local' or tcp://HOST:PORT, got {args.scheduler!r}", file=sys.stderr)
        return 2
    try:
        plan = load_sweep(args.sweep)
    except SweepError as exc:
        print(f"swarmgcs sweep: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    with run_log(args.out):  # DIR/swarmgcs.log, local workers included
        records = run_sweep(plan, args.out, scheduler=args.scheduler, workers=args.workers,
                            log=lambda line: print(line, flush=True))
    failed = sum(r["status"] != "ok" for r in records)
    print(f"sweep: wrote {args.out}/results.csv ({len(records)} rows, {failed} failed) and summary.png")
    return 1 if failed else 0
