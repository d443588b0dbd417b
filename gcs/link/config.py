"""``LinkConfig``: which ports the link binds, who it says it is, and its rates and timeouts."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gcs.link.codec import SigningConfig
from gcs.link.enums import MavComponent, MsgId
from gcs.link.transport import PortRole
from px4_contract import API_REMOTE_BASE, GCS_REMOTE

__all__ = ["LinkConfig"]


@dataclass(frozen=True, slots=True)
class LinkConfig:
    host: str = "0.0.0.0"
    port_offset: int = 0
    api_ports: tuple[int, ...] = tuple(range(API_REMOTE_BASE, API_REMOTE_BASE + 10))
    gcs_port: int | None = GCS_REMOTE
    system_id: int = 255
    component_id: int = int(MavComponent.MISSIONPLANNER)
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

    def bind_ports(self) -> list[tuple[int, PortRole]]:
        ports = [(p + self.port_offset, PortRole.API) for p in self.api_ports]
        if self.gcs_port is not None:
            ports.append((self.gcs_port + self.port_offset, PortRole.GCS))
        return ports
