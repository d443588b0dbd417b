"""MAVLink values the vehicle side uses, as enums (numbers from the MAVLink common dialect).

The values the GCS link needs too live in ``px4_contract.mavlink_enums`` and are re-exported
here under the vehicle side's names; only the vehicle's own flags are defined below."""

from __future__ import annotations

from enum import IntFlag

from px4_contract.mavlink_enums import MavCmd, MavFrame, MavResult, MavState  # noqa: F401 (re-exported)
from px4_contract.mavlink_enums import MavLandedState as LandedState  # noqa: F401
from px4_contract.mavlink_enums import MavModeFlag as ModeFlag  # noqa: F401


class SensorBit(IntFlag):
    GYRO = 0x1
    ACCEL = 0x2
    MAG = 0x4
    ABS_PRESSURE = 0x8
    GPS = 0x20
    ANGULAR_RATE_CONTROL = 0x400
    ATTITUDE_STABILIZATION = 0x800
    YAW_POSITION = 0x1000
    Z_ALTITUDE_CONTROL = 0x2000
    XY_POSITION_CONTROL = 0x4000
    MOTOR_OUTPUTS = 0x8000
    AHRS = 0x200000
    BATTERY = 0x2000000
    PREARM_CHECK = 0x10000000


class Capability(IntFlag):
    MISSION_FLOAT = 1
    PARAM_FLOAT = 2
    MISSION_INT = 4
    COMMAND_INT = 8
    PARAM_ENCODE_BYTEWISE = 16
    SET_ATTITUDE_TARGET = 64
    SET_POSITION_TARGET_LOCAL_NED = 128
    SET_POSITION_TARGET_GLOBAL_INT = 256
    MAVLINK2 = 8192
    MISSION_FENCE = 65536
    MISSION_RALLY = 131072


MAV_TYPE_QUADROTOR = 2
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_PX4 = 12
FORCE_DISARM_MAGIC = 21196
