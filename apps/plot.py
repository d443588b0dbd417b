"""``swarmgcs plot RUN_DIR [RUN_DIR_B --out DIR]``: (re)draw a run's figures, or compare two."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_dir", type=Path, help="a run directory written by swarmgcs run")
    parser.add_argument("other", type=Path, nargs="?", help="a second run: draw the two side by side")
    parser.add_argument("--out", type=Path, help="where the side-by-side figures go (default: the first run's directory)")


def run(args: argparse.Namespace) -> int:
    from scenarios.plots import plot_compare, plot_run

    for d in (args.run_dir, args.other):
        if d is not None and not (d / "timeseries.csv").is_file():
            print(f"swarmgcs plot: {d}: not a run directory (no timeseries.csv)", file=sys.stderr)
            return 2
    written = plot_run(args.run_dir) if args.other is None else plot_compare(args.run_dir, args.other, args.out or args.run_dir)
    for path in written:
        print(path)
    return 0
