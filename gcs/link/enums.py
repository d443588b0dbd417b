"""MAVLink values the link uses, as IntEnums named as in the MAVLink common dialect.

PX4's own custom modes live in ``px4_contract`` (shared with ``vehicles/``)."""

from __future__ import annotations

import enum

from px4_contract.mavlink_enums import (  # shared with vehicles/: one definition of each; re-exported
    MavAutopilot as MavAutopilot,
    MavCmd as MavCmd,
    MavFrame as MavFrame,
    MavLandedState as MavLandedState,
    MavModeFlag as MavModeFlag,
    MavResult as MavResult,
    MavState as MavState,
    MavType as MavType,
)


class MavComponent(enum.IntEnum):
    ALL = 0
    AUTOPILOT1 = 1
    MISSIONPLANNER = 190


class MsgId(enum.IntEnum):
    """Message ids we refer to by number (SET_MESSAGE_INTERVAL, REQUEST_MESSAGE, the tlog)."""

    HEARTBEAT = 0
    SYS_STATUS = 1
    PARAM_VALUE = 22
    ATTITUDE = 30
    LOCAL_POSITION_NED = 32
    GLOBAL_POSITION_INT = 33
    GPS_GLOBAL_ORIGIN = 49
    COMMAND_ACK = 77
    POSITION_TARGET_LOCAL_NED = 85
    BATTERY_STATUS = 147
    HOME_POSITION = 242
    EXTENDED_SYS_STATE = 245
    STATUSTEXT = 253


class PositionTargetTypemask(enum.IntFlag):
    """POSITION_TARGET_TYPEMASK: bits set mean *ignore* that field."""

    X_IGNORE = 1
    Y_IGNORE = 2
    Z_IGNORE = 4
    VX_IGNORE = 8
    VY_IGNORE = 16
    VZ_IGNORE = 32
    AX_IGNORE = 64
    AY_IGNORE = 128
    AZ_IGNORE = 256
    FORCE_SET = 512
    YAW_IGNORE = 1024
    YAW_RATE_IGNORE = 2048


# velocity + yaw: position, acceleration and yaw rate ignored
VELOCITY_YAW_TYPEMASK = (PositionTargetTypemask.X_IGNORE | PositionTargetTypemask.Y_IGNORE
                         | PositionTargetTypemask.Z_IGNORE | PositionTargetTypemask.AX_IGNORE
                         | PositionTargetTypemask.AY_IGNORE | PositionTargetTypemask.AZ_IGNORE
                         | PositionTargetTypemask.YAW_RATE_IGNORE)

ARM_FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2: force arm/disarm (PX4, ArduPilot)


class CommandOutcome(enum.StrEnum):
    """How a command attempt ended, from the GCS side (MAV_RESULT plus what never reached one)."""

    ACCEPTED = "accepted"
    REJECTED = "rejected"  # a COMMAND_ACK other than ACCEPTED / IN_PROGRESS (see mav_result)
    TIMEOUT = "timeout"  # no final ACK after every retry
    NOT_SENT = "not_sent"  # unknown, lost or duplicate sysid: refused before sending
    CANCELLED = "cancelled"
