"""The link's command-line options, shared by every command that builds a ``LinkConfig``
(``console``, ``view``, ``run --backend sitl``, ``chaos``): ``--gcs-link``, the MAVLink
identity ``--mav-sysid`` / ``--mav-compid`` and the tlogs' ``--tlog-segment-mb`` /
``--tlog-budget-mb``; and the tick log's ``--ticklog-segment-mb`` / ``--ticklog-budget-mb``, for
the commands that run for as long as a person keeps them and write one (``console``, ``soak``;
``view`` writes no logs and refuses all four)."""

from __future__ import annotations

import argparse
import math

from gcs.link.config import DEFAULT_COMPONENT_ID, DEFAULT_SYSTEM_ID, LinkOptions

__all__ = ["LinkOptions", "add_link_arguments", "add_ticklog_arguments", "add_tlog_arguments", "link_options",
           "ticklog_options", "tlog_options"]


def add_link_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("MAVLink link")
    group.add_argument("--gcs-link", action="store_true",
                       help="also take PX4's GCS link (UDP 14550); by default it is left to a ground station "
                            "such as QGroundControl and only the offboard-API ports 14540..14549 are used")
    group.add_argument("--mav-sysid", type=int, default=DEFAULT_SYSTEM_ID, metavar="ID",
                       help=f"our MAVLink system id (default {DEFAULT_SYSTEM_ID}; QGroundControl is 255)")
    group.add_argument("--mav-compid", type=int, default=DEFAULT_COMPONENT_ID, metavar="ID",
                       help=f"our MAVLink component id (default {DEFAULT_COMPONENT_ID}, MAV_COMP_ID_MISSIONPLANNER)")
    add_tlog_arguments(group)


def _add_segment_arguments(group: argparse._ActionsContainer, name: str, segments: str, whole: str,
                           together: str) -> None:
    group.add_argument(f"--{name}-segment-mb", type=float, default=None, metavar="MB",
                       help=f"close {segments} at this size and go on in a new one; default: {whole}")
    group.add_argument(f"--{name}-budget-mb", type=float, default=None, metavar="MB",
                       help=f"with --{name}-segment-mb: delete the oldest closed segments while {together} "
                            "exceed this; default: delete nothing")


def add_tlog_arguments(group: argparse._ActionsContainer) -> None:
    _add_segment_arguments(group, "tlog", "each vehicle's tlog (sysid_001.0001.tlog, ... then sysid_001.tlog, "
                           "the one being written)", "one file per vehicle", "all tlogs together")


def add_ticklog_arguments(group: argparse._ActionsContainer) -> None:
    _add_segment_arguments(group, "ticklog", "the tick log (ticks.0001.jsonl, ... then ticks.jsonl, the one "
                           "being written)", "one file", "the tick log's files together")


def _segment_budget(segment: float | None, budget: float | None, name: str) -> tuple[float | None, float | None]:
    for flag, v in ((f"--{name}-segment-mb", segment), (f"--{name}-budget-mb", budget)):
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ValueError(f"{flag}: expected a number of MB > 0, got {v}")
    if budget is not None and segment is None:
        raise ValueError(f"--{name}-budget-mb needs --{name}-segment-mb (only closed segments are deleted)")
    return segment, budget


def tlog_options(args: argparse.Namespace) -> tuple[float | None, float | None]:
    """``--tlog-segment-mb`` and ``--tlog-budget-mb``; ValueError (one line naming the flag)."""
    return _segment_budget(args.tlog_segment_mb, args.tlog_budget_mb, "tlog")


def ticklog_options(args: argparse.Namespace) -> tuple[float | None, float | None]:
    """``--ticklog-segment-mb`` and ``--ticklog-budget-mb``; ValueError (one line naming the flag)."""
    return _segment_budget(args.ticklog_segment_mb, args.ticklog_budget_mb, "ticklog")


def link_options(args: argparse.Namespace) -> LinkOptions:
    """The options from ``args``; ValueError (one line naming the flag) when out of range."""
    if not 1 <= args.mav_sysid <= 255:
        raise ValueError(f"--mav-sysid: expected 1..255, got {args.mav_sysid}")
    if not 2 <= args.mav_compid <= 255:
        raise ValueError(f"--mav-compid: expected 2..255 (0 is broadcast, 1 the autopilot), got {args.mav_compid}")
    segment, budget = tlog_options(args)
    return LinkOptions(gcs_link=bool(args.gcs_link), system_id=args.mav_sysid, component_id=args.mav_compid,
                       tlog_segment_mb=segment, tlog_budget_mb=budget)
