"""The ``swarmgcs`` command: a thin dispatcher.

Each subcommand lives in its own module and is imported only when used, so that
``swarmgcs run`` never pays for Textual, ``swarmgcs vehicles`` never imports the GCS maths and
``swarmgcs --help`` imports none of them. A subcommand whose optional stack (an extra) is
missing exits 2 with one line naming the extra (gcs/extras.py).
A subcommand module exposes ``add_arguments(parser)`` and ``run(args) -> int``.
Exit status 2 means bad input (usage, files, values); the message is one line on stderr.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.metadata
import sys
from collections.abc import Sequence

from gcs.extras import MissingExtra, missing_extra
from gcs.logs import LEVELS
from gcs.logs import setup as setup_logging

# name -> (module, one-line help). Add a line here to add a subcommand. The modules are this
# package's but two: ``vehicles.launcher``, which the loop and the benches also start as
# ``python -m vehicles`` (so it cannot live above them), and ``scenarios.reproduce``, whose
# parser sits with the experiments it runs.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "run": ("apps.run", "run a scenario file and write metrics, time series and plots"),
    "sweep": ("apps.sweep", "run a parameter sweep locally or on a Dask cluster"),
    "reproduce": ("scenarios.reproduce", "rerun the paper's experiments: figures and a claims table"),
    "plot": ("apps.plot", "draw a run's figures, or two runs side by side"),
    "compare": ("apps.compare", "print two runs' metrics side by side"),
    "demo": ("apps.demo", "the README's demo"),
    "bench": ("apps.bench", "benchmarks that print figures and ratios"),
    "vehicles": ("vehicles.launcher", "start N simulated PX4-like vehicles on PX4 SITL ports"),
    "vr": ("apps.vr", "VR controller tools: probe, calibrate, record"),
    "view": ("apps.view", "serve the 3-D view (and WebXR or gamepad input) in the browser"),
    "console": ("apps.console", "the operator console (Textual)"),
    "chaos": ("apps.chaos", "run the fault suite and print its figures"),
    "soak": ("apps.soak", "fly a GCS for simulated hours and report memory, descriptors, ticks per hour"),
    "keys": ("apps.keys", "MAVLink signing keys"),
    "trial": ("apps.trial", "HSI trials: run a subject's protocol, report across subjects and operators"),
}


def version() -> str:
    try:
        return importlib.metadata.version("swarmgcs")
    except importlib.metadata.PackageNotFoundError:  # a source checkout on sys.path, not installed
        return "unknown (not installed)"


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser; only ``only``'s module is imported (none for ``swarmgcs --help``)."""
    parser = argparse.ArgumentParser(prog="swarmgcs", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"swarmgcs {version()}")
    parser.add_argument("--log-level", choices=LEVELS, default=None, type=str.lower,
                        help="what reaches stderr (default warning); a run's swarmgcs.log holds info or finer")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        # also accepted after the subcommand (swarmgcs run canyon --log-level info)
        p.add_argument("--log-level", choices=LEVELS, default=argparse.SUPPRESS, type=str.lower, help=argparse.SUPPRESS)
        if name == only:
            module = importlib.import_module(module_name)
            module.add_arguments(p)
            p.set_defaults(_module=module_name)
    return parser


def _chosen(args_list: list[str]) -> str | None:
    """The subcommand's name: the first word that is neither an option nor --log-level's value."""
    skip = False
    for arg in args_list:
        if skip:
            skip = False
        elif arg == "--log-level":
            skip = True
        elif not arg.startswith("-"):
            return arg
    return None


def main(argv: Sequence[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    chosen = _chosen(args_list)
    only = chosen if chosen in SUBCOMMANDS else None
    if only is None and chosen is not None:
        known = ", ".join(SUBCOMMANDS)
        print(f"swarmgcs: unknown command {chosen!r} (commands: {known})", file=sys.stderr)
        return 2
    try:
        parser = build_parser(only)
        args = parser.parse_args(args_list)
        setup_logging(args.log_level)
        module = importlib.import_module(args._module)
        return int(module.run(args) or 0)
    except KeyboardInterrupt:
        return 130
    except (ImportError, MissingExtra) as exc:
        hint = missing_extra(exc)
        if hint is None:
            raise
        print(f"swarmgcs {chosen}: {hint}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
