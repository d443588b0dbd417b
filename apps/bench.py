"""``swarmgcs bench NAME``: run one benchmark (or ``all``) and print its figures."""

from __future__ import annotations

import argparse
import importlib

# name -> module exposing ``main(quick: bool) -> int``. Add a line to add a benchmark.
BENCHES: dict[str, str] = {
    "swarm": "scenarios.bench",  # gcs.bench.swarm, then the runner at N = 10 000
    "vehicles": "scenarios.bench_vehicles",  # vehicles.bench, then 16 F450s with the GCS (sitl backend)
    "console": "gcs.bench.console",
    "loop": "gcs.bench.loop",
    "vr": "vr_input.bench",
    "desired": "gcs.bench.desired",  # not a timing: how long d_i is (docs/maths.md quotes its table)
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", choices=[*BENCHES, "all"], help="which benchmark")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")


def run(args: argparse.Namespace) -> int:
    names = list(BENCHES) if args.name == "all" else [args.name]
    status = 0
    for name in names:
        print(f"== bench {name}")
        module = importlib.import_module(BENCHES[name])
        status = max(status, int(module.main(quick=args.quick) or 0))
    return status
