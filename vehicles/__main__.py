"""``python -m vehicles ARGS``: ``swarmgcs vehicles ARGS`` without the ``swarmgcs`` dispatcher.

What a process that starts a fleet runs (``gcs.loop.vehicles_proc``, the vehicle bench): the
dispatcher lives in ``apps``, above everything that starts vehicles. Logging comes from the
parent's environment (``SWARMGCS_LOG_LEVEL``, ``SWARMGCS_LOG_FILE``), as for the workers.
"""

from __future__ import annotations

import argparse
import sys

from vehicles.launcher import add_arguments, run
from vehicles.worker import logging_from_env


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="swarmgcs vehicles", description="start N simulated PX4-like vehicles")
    add_arguments(parser)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    logging_from_env()
    return int(run(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
