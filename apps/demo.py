"""``swarmgcs demo``: the README's first command.

Starts the operator console on 16 simulated F450s in the paper's canyon (the wall with one
gap), with the keyboard as the operator, and takes off and starts the swarm by itself:

    swarmgcs console --embedded 16 --scenario canyon --operator keyboard --autostart

With no terminal (CI, a pipe) it runs the same console headless for ``--headless`` seconds
(default 30) and quits, landing the fleet; ``--count``/``--model`` make that cheaper in tests.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NO_TERMINAL_SECONDS = 75.0  # long enough for 16 F450s to take off and fly as a swarm


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--count", type=int, default=16, help="number of vehicles (default 16)")
    parser.add_argument("--model", choices=["f450", "point"], default="f450", help="vehicle model (default f450)")
    parser.add_argument("--headless", type=float, default=None, metavar="SECONDS",
                        help=f"run without a terminal for SECONDS (default {NO_TERMINAL_SECONDS:g} when stdout "
                             "is not a terminal)")
    parser.add_argument("--speed-factor", type=float, default=1.0, help="simulated time per wall-clock time")
    parser.add_argument("--out", type=Path, default=None, help="run directory (default runs/console-<time>)")
    parser.add_argument("--port-offset", type=int, default=0, help="add this to every port (tests)")


def console_argv(args: argparse.Namespace, *, tty: bool) -> list[str]:
    argv = ["--embedded", str(args.count), "--model", args.model, "--scenario", "canyon",
            "--operator", "keyboard", "--autostart", "--takeoff-alt", "15", "--speed-factor", repr(args.speed_factor),
            "--port-offset", str(args.port_offset)]
    headless = args.headless if args.headless is not None else (None if tty else NO_TERMINAL_SECONDS)
    if headless is not None:
        argv += ["--headless", repr(float(headless))]
    if args.out is not None:
        argv += ["--out", str(args.out)]
    return argv


def run(args: argparse.Namespace) -> int:
    from apps import console as cli

    tty = sys.stdin.isatty() and sys.stdout.isatty()
    parser = argparse.ArgumentParser(prog="swarmgcs console")
    cli.add_arguments(parser)
    console_args = parser.parse_args(console_argv(args, tty=tty))
    if not tty:
        print(f"demo: no terminal: running the console headless for {console_args.headless:g} s", flush=True)
    return cli.run(console_args)
