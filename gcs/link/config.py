"""``LinkConfig``: which ports the link binds, who it says it is, and its rates and timeouts.

By default the link is an offboard-API client, as MAVSDK is: it binds PX4's API ports
(14540..14549) only and leaves the GCS port (14550) to a ground station such as QGroundControl;
``gcs_port=GCS_REMOTE`` (``--gcs-link``) opts in to the GCS link as well. Its identity is its
own: sysid 245, compid 190 (MAV_COMP_ID_MISSIONPLANNER), not QGroundControl's 255/190; see
docs/link.md "Beside a ground station".
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gcs.link.codec import SigningConfig
from gcs.link.enums import MavComponent, MsgId
from gcs.link.transport import PortRole
from gcs.segments import check_config_sizes_mb
from px4_contract import API_REMOTE_BASE, GCS_REMOTE

__all__ = ["DEFAULT_COMPONENT_ID", "DEFAULT_SYSTEM_ID", "GCS_REMOTE", "LinkConfig", "LinkOptions"]

# our MAVLink identity: a GCS / developer-API system id near the top of the range but not
# QGroundControl's or MAVProxy's 255, and the component id MAVLink names for "GCS or developer API"
DEFAULT_SYSTEM_ID = 245
DEFAULT_COMPONENT_ID = int(MavComponent.MISSIONPLANNER)


@dataclass(frozen=True, slots=True)
class LinkConfig:
    host: str = "0.0.0.0"
    port_offset: int = 0
    api_ports: tuple[int, ...] = tuple(range(API_REMOTE_BASE, API_REMOTE_BASE + 10))
    gcs_port: int | None = None  # GCS_REMOTE (14550) to take PX4's GCS link too (--gcs-link)
    system_id: int = DEFAULT_SYSTEM_ID
    component_id: int = DEFAULT_COMPONENT_ID
    heartbeat_hz: float = 1.0
    offboard_rate_hz: float = 20.0
    lost_after_s: float = 1.5
    command_timeout_s: float = 0.5
    # sped-up runs: never wait less than this much *wall* time for an ACK (a vehicle process that
    # falls behind its simulated clock on a busy machine must not turn into a timeout)
    command_timeout_min_wall_s: float = 0.25
    command_attempts: int = 3
    commands_in_flight: int = 32  # outstanding COMMAND_LONGs at once (a group verb queues the rest)
    in_progress_timeout_s: float = 5.0
    signing: SigningConfig | None = None
    tlog_dir: Path | None = None
    # each vehicle's tlog closed and numbered every this many MB, and the oldest closed segments
    # deleted while all of them exceed the budget (gcs/link/tlog.py); None: one file, kept whole
    tlog_segment_mb: float | None = None
    tlog_budget_mb: float | None = None
    # requested on discovery with SET_MESSAGE_INTERVAL (message id -> Hz). HEARTBEAT faster than
    # PX4's 1 Hz so that one lost heartbeat under packet loss does not read as a lost vehicle
    message_rates_hz: tuple[tuple[int, float], ...] = ((int(MsgId.HEARTBEAT), 4.0),
                                                      (int(MsgId.LOCAL_POSITION_NED), 10.0))

    def __post_init__(self) -> None:
        if not 2.0 < self.offboard_rate_hz <= 200.0:
            raise ValueError(f"LinkConfig.offboard_rate_hz must be in (2, 200] (PX4 needs > 2 Hz), "
                             f"got {self.offboard_rate_hz!r}")
        if self.command_attempts < 1 or self.command_timeout_s <= 0:
            raise ValueError("LinkConfig.command_attempts must be >= 1 and command_timeout_s > 0")
        if self.lost_after_s <= 0 or self.heartbeat_hz <= 0:
            raise ValueError("LinkConfig.lost_after_s and heartbeat_hz must be > 0")
        if not 1 <= self.system_id <= 255 or not 1 <= self.component_id <= 255:
            raise ValueError(f"LinkConfig.system_id and component_id must be 1..255 (0 is broadcast), "
                             f"got {self.system_id}/{self.component_id}")
        if self.component_id == 1:
            raise ValueError("LinkConfig.component_id 1 is the autopilot's (MAV_COMP_ID_AUTOPILOT1)")
        check_config_sizes_mb("LinkConfig", "tlog_segment_mb", self.tlog_segment_mb, "tlog_budget_mb",
                              self.tlog_budget_mb)

    def bind_ports(self) -> list[tuple[int, PortRole]]:
        ports = [(p + self.port_offset, PortRole.API) for p in self.api_ports]
        if self.gcs_port is not None:
            ports.append((self.gcs_port + self.port_offset, PortRole.GCS))
        return ports


@dataclass(frozen=True, slots=True)
class LinkOptions:
    """What an operator chooses about the link on a command line (``--gcs-link``, ``--mav-sysid``,
    ``--mav-compid``, ``--tlog-segment-mb``, ``--tlog-budget-mb``); ``config_kwargs()`` are the
    matching ``LinkConfig`` fields."""

    gcs_link: bool = False
    system_id: int = DEFAULT_SYSTEM_ID
    component_id: int = DEFAULT_COMPONENT_ID
    tlog_segment_mb: float | None = None
    tlog_budget_mb: float | None = None

    def config_kwargs(self) -> dict[str, object]:
        return {"gcs_port": GCS_REMOTE if self.gcs_link else None, "system_id": self.system_id,
                "component_id": self.component_id, "tlog_segment_mb": self.tlog_segment_mb,
                "tlog_budget_mb": self.tlog_budget_mb}
