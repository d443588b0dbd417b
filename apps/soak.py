"""``swarmgcs soak``: a GCS left running for hours, measured once per simulated hour.

    swarmgcs soak [--sim-hours H] --out DIR [--count 16] [--model point|f450]
                  [--speed-factor K] [--hour-s S] [--no-kill]
                  [--tlog-segment-mb MB [--tlog-budget-mb MB]]

Flies the vehicles in lockstep through the console's port, headless (gcs/chaos/soak.py: milling,
the pulse operator cycling, the last vehicle killed and restarted once an hour), and writes
``DIR/soak.json`` (``{"hours": [{"hour", "rss_mb", "open_fds", "tick_hz", "late_ticks",
"lost_ticks", "unaccounted", "latency_ms_p99", "tlog_mb"}, ...]}``) and prints the table.
Exit 0 when the targets held (resident memory and descriptors growing less than 5 % per hour
after the first, no lost tick, no vehicle unaccounted for), 1 otherwise, 2 on bad arguments.
docs/reliability.md has the figures.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path
from typing import Any

from gcs.chaos.soak import SoakConfig, run_soak, table
from gcs.loop.link_options import add_ticklog_arguments, add_tlog_arguments, ticklog_options, tlog_options

GROWTH_PER_HOUR = 0.05  # the target: < 5 % growth per simulated hour after the first


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sim-hours", type=float, default=8.0, help="simulated hours to fly (default 8)")
    parser.add_argument("--out", type=Path, required=True, help="where soak.json, the tlogs and the logs go")
    parser.add_argument("--count", type=int, default=16, help="vehicles (default 16)")
    parser.add_argument("--model", choices=("point", "f450"), default="point",
                        help="vehicle model (default point: the soak is about the GCS)")
    parser.add_argument("--speed-factor", type=float, default=20.0,
                        help="the lockstep clock's ceiling (default 20; the box decides what it gets)")
    parser.add_argument("--hour-s", type=float, default=3600.0,
                        help="simulated seconds per report row (default 3600: one row an hour)")
    parser.add_argument("--no-kill", action="store_true", help="do not kill and restart a vehicle each row")
    add_tlog_arguments(parser)
    add_ticklog_arguments(parser)


def verdict(report: dict[str, Any]) -> list[str]:
    """What missed the targets, one line each (empty: all held)."""
    rows = report["hours"]
    misses = [f"error: {report['error']}"] if report.get("error") else []
    if not rows:
        return misses + ["no row was measured"]
    for a, b in zip(rows[1:], rows[2:]):
        for key in ("rss_mb", "open_fds"):
            if b[key] > a[key] * (1.0 + GROWTH_PER_HOUR):
                misses.append(f"hour {b['hour']}: {key} grew {a[key]} -> {b[key]} (more than 5 %)")
    for r in rows:
        if r["lost_ticks"] or r["unaccounted"]:
            misses.append(f"hour {r['hour']}: {r['lost_ticks']} lost ticks, {r['unaccounted']} vehicles unaccounted")
    return misses


def run(args: argparse.Namespace) -> int:
    if not args.sim_hours > 0 or not 2 <= args.count <= 48 or not 0.1 <= args.speed_factor <= 100 \
            or not args.hour_s >= 10.0:
        print("swarmgcs soak: --sim-hours must be > 0, --count 2..48, --speed-factor 0.1..100, --hour-s >= 10",
              file=sys.stderr)
        return 2
    try:
        segment_mb, budget_mb = tlog_options(args)
        tick_segment_mb, tick_budget_mb = ticklog_options(args)
    except ValueError as exc:
        print(f"swarmgcs soak: {exc}", file=sys.stderr)
        return 2
    cfg = SoakConfig(sim_hours=args.sim_hours, hour_s=args.hour_s, n=args.count, model=args.model,
                     speed_factor=args.speed_factor, kill=not args.no_kill, tlog_segment_mb=segment_mb,
                     tlog_budget_mb=budget_mb, ticklog_segment_mb=tick_segment_mb, ticklog_budget_mb=tick_budget_mb)
    report = asyncio.run(run_soak(cfg, args.out))
    print(table(report["hours"]))
    misses = verdict(report)
    for line in misses:
        print(f"swarmgcs soak: {line}", file=sys.stderr)
    print(f"swarmgcs soak: {len(report['hours'])} rows in {report['wall_s']:.0f} s wall, "
          f"{report['land_accepted']} landings accepted; {args.out / 'soak.json'}", file=sys.stderr)
    return 0 if not misses else 1
