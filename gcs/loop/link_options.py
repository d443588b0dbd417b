"""The link's command-line options, shared by every command that builds a ``LinkConfig``
(``console``, ``view``, ``run --backend sitl``, ``chaos``): ``--gcs-link`` and the MAVLink
identity ``--mav-sysid`` / ``--mav-compid``."""

from __future__ import annotations

import argparse

from gcs.link.config import DEFAULT_COMPONENT_ID, DEFAULT_SYSTEM_ID, LinkOptions

__all__ = ["LinkOptions", "add_link_arguments", "link_options"]


def add_link_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("MAVLink link")
    group.add_argument("--gcs-link", action="store_true",
                       help="also take PX4's GCS link (UDP 14550); by default it is left to a ground station "
                            "such as QGroundControl and only the offboard-API ports 14540..14549 are used")
    group.add_argument("--mav-sysid", type=int, default=DEFAULT_SYSTEM_ID, metavar="ID",
                       help=f"our MAVLink system id (default {DEFAULT_SYSTEM_ID}; QGroundControl is 255)")
    group.add_argument("--mav-compid", type=int, default=DEFAULT_COMPONENT_ID, metavar="ID",
                       help=f"our MAVLink component id (default {DEFAULT_COMPONENT_ID}, MAV_COMP_ID_MISSIONPLANNER)")


def link_options(args: argparse.Namespace) -> LinkOptions:
    """The options from ``args``; ValueError (one line naming the flag) when out of range."""
    if not 1 <= args.mav_sysid <= 255:
        raise ValueError(f"--mav-sysid: expected 1..255, got {args.mav_sysid}")
    if not 2 <= args.mav_compid <= 255:
        raise ValueError(f"--mav-compid: expected 2..255 (0 is broadcast, 1 the autopilot), got {args.mav_compid}")
    return LinkOptions(gcs_link=bool(args.gcs_link), system_id=args.mav_sysid, component_id=args.mav_compid)
