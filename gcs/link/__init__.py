"""MAVLink link to PX4-like vehicles: codec, transport, per-vehicle records, commands, offboard
streaming, frame alignment, tlogs. Knows nothing of Couzin."""

from gcs.link.codec import Codec, SigningConfig
from gcs.link.enums import CommandOutcome, MavCmd, MavLandedState, MavResult, MsgId
from gcs.link.fleet import Fleet
from gcs.link.link import CommandResult, EventKind, Link, LinkConfig, LinkEvent
from gcs.link.transport import PortRole, open_udp_endpoint

__all__ = ["Codec", "CommandOutcome", "CommandResult", "EventKind", "Fleet", "Link", "LinkConfig", "LinkEvent",
           "MavCmd", "MavLandedState", "MavResult", "MsgId", "PortRole", "SigningConfig",
           "open_udp_endpoint"]
