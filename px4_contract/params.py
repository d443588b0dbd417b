"""The PX4 parameters our vehicles implement: names, MAV_PARAM_TYPE, PX4 defaults, units.

PX4 sends every parameter in PARAM_VALUE.param_value (a float field) *bytewise*: an INT32
parameter's four bytes are reinterpreted as a float32, not converted (MAVLink parameter
protocol, "bytewise" encoding; PX4 sets MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE).
Defaults from the PX4 parameter reference (docs.px4.io, "Parameter Reference").
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import IntEnum


class ParamType(IntEnum):
    """MAV_PARAM_TYPE values PX4 uses."""

    INT32 = 6
    REAL32 = 9


class OffboardLossAction(IntEnum):
    """COM_OBL_RC_ACT (PX4 >= 1.14 name): action when offboard setpoints stop."""

    POSITION = 0
    ALTITUDE = 1
    MANUAL = 2
    RETURN = 3
    LAND = 4
    HOLD = 5
    TERMINATE = 6
    DISARM = 7


class DllAction(IntEnum):
    """NAV_DLL_ACT: action on GCS data-link loss."""

    DISABLED = 0
    HOLD = 1
    RETURN = 2
    LAND = 3
    TERMINATE = 5
    DISARM = 6


class GeofenceAction(IntEnum):
    """GF_ACTION: action on geofence breach."""

    NONE = 0
    WARNING = 1
    HOLD = 2
    RETURN = 3
    TERMINATE = 4
    LAND = 5


@dataclass(frozen=True)
class ParamSpec:
    name: str
    type: ParamType
    default: float
    unit: str
    description: str
    min_value: float = -math.inf
    max_value: float = math.inf


PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("MAV_SYS_ID", ParamType.INT32, 1, "", "MAVLink system id", 1, 250),
    ParamSpec("MAV_TYPE", ParamType.INT32, 2, "", "MAV_TYPE (2 = quadrotor)", 0, 30),
    ParamSpec("MIS_TAKEOFF_ALT", ParamType.REAL32, 2.5, "m", "take-off altitude above home", 0, 80),
    ParamSpec("MPC_XY_VEL_MAX", ParamType.REAL32, 12.0, "m/s", "max horizontal velocity", 0, 20),
    ParamSpec("MPC_Z_VEL_MAX_UP", ParamType.REAL32, 3.0, "m/s", "max ascent velocity", 0.5, 8),
    ParamSpec("MPC_Z_VEL_MAX_DN", ParamType.REAL32, 1.5, "m/s", "max descent velocity", 0.5, 4),
    ParamSpec("MPC_TILTMAX_AIR", ParamType.REAL32, 45.0, "deg", "max tilt in air", 20, 89),
    ParamSpec("MPC_ACC_HOR", ParamType.REAL32, 3.0, "m/s^2", "horizontal acceleration (auto)", 2, 15),
    ParamSpec("MPC_XY_CRUISE", ParamType.REAL32, 5.0, "m/s", "default horizontal velocity in mission", 3, 20),
    ParamSpec("NAV_ACC_RAD", ParamType.REAL32, 10.0, "m", "default acceptance radius", 0.05, 200),
    ParamSpec("MPC_LAND_SPEED", ParamType.REAL32, 0.7, "m/s", "landing descent speed", 0.6, 4),
    ParamSpec("MPC_TKO_SPEED", ParamType.REAL32, 1.5, "m/s", "take-off climb speed", 1, 5),
    ParamSpec("MPC_XY_VEL_P_ACC", ParamType.REAL32, 1.8, "1/s", "horizontal velocity P gain", 1.2, 5),
    ParamSpec("MPC_XY_VEL_I_ACC", ParamType.REAL32, 0.4, "1/s^2", "horizontal velocity I gain", 0, 60),
    ParamSpec("MPC_XY_VEL_D_ACC", ParamType.REAL32, 0.2, "", "horizontal velocity D gain", 0.1, 2),
    ParamSpec("MPC_Z_VEL_P_ACC", ParamType.REAL32, 4.0, "1/s", "vertical velocity P gain", 2, 15),
    ParamSpec("MPC_Z_VEL_I_ACC", ParamType.REAL32, 2.0, "1/s^2", "vertical velocity I gain", 0.2, 3),
    ParamSpec("MPC_XY_P", ParamType.REAL32, 0.95, "1/s", "horizontal position P gain", 0, 2),
    ParamSpec("MPC_Z_P", ParamType.REAL32, 1.0, "1/s", "vertical position P gain", 0, 1.5),
    ParamSpec("MPC_THR_HOVER", ParamType.REAL32, 0.5, "", "hover thrust (initial estimate)", 0.1, 0.8),
    ParamSpec("RTL_RETURN_ALT", ParamType.REAL32, 60.0, "m", "RTL return altitude above home", 0, 150),
    ParamSpec("COM_OF_LOSS_T", ParamType.REAL32, 1.0, "s", "offboard loss timeout", 0, 60),
    ParamSpec("COM_OBL_RC_ACT", ParamType.INT32, 0, "", "offboard loss action", 0, 7),
    ParamSpec("NAV_DLL_ACT", ParamType.INT32, 0, "", "data-link loss action", 0, 6),
    ParamSpec("COM_DL_LOSS_T", ParamType.INT32, 10, "s", "data-link loss timeout", 5, 300),
    ParamSpec("COM_DISARM_LAND", ParamType.REAL32, 2.0, "s", "auto-disarm delay after landing (<0 off)", -1, 20),
    ParamSpec("COM_DISARM_PRFLT", ParamType.REAL32, 10.0, "s", "auto-disarm if no take-off (<0 off)", -1, 20),
    ParamSpec("GF_MAX_HOR_DIST", ParamType.REAL32, 0.0, "m", "geofence horizontal radius (0 off)", 0, 10000),
    ParamSpec("GF_MAX_VER_DIST", ParamType.REAL32, 0.0, "m", "geofence max height (0 off)", 0, 10000),
    ParamSpec("GF_ACTION", ParamType.INT32, 2, "", "geofence breach action", 0, 5),
    # Follow-Me (PX4 src/modules/flight_mode_manager/tasks/FollowTarget/follow_target_params.c)
    ParamSpec("FLW_TGT_HT", ParamType.REAL32, 8.0, "m", "follow height above home (or the target)", 8, math.inf),
    ParamSpec("FLW_TGT_DST", ParamType.REAL32, 8.0, "m", "follow distance", 1, math.inf),
    ParamSpec("FLW_TGT_FA", ParamType.REAL32, 180.0, "deg", "follow angle (0 front, clockwise; 180 behind)",
              -180, 180),
    ParamSpec("FLW_TGT_RS", ParamType.REAL32, 0.1, "", "target estimator responsiveness (lower: faster)", 0, 1),
    ParamSpec("FLW_TGT_ALT_M", ParamType.INT32, 0, "", "altitude mode (0 constant, 1 terrain, 2 track target)", 0, 2),
    ParamSpec("FLW_TGT_MAX_VEL", ParamType.REAL32, 5.0, "m/s", "max tangential speed round the target", 0, 20),
)

PARAMS_BY_NAME: dict[str, ParamSpec] = {p.name: p for p in PARAMS}


def encode_param_value(value: float, param_type: ParamType) -> float:
    """The float that goes into PARAM_VALUE/PARAM_SET.param_value (PX4 bytewise encoding)."""
    if param_type == ParamType.INT32:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(struct.unpack("<f", struct.pack("<f", float(value)))[0])


def decode_param_value(wire_value: float, param_type: ParamType) -> float | int:
    """The parameter's value from PARAM_VALUE/PARAM_SET.param_value (PX4 bytewise encoding)."""
    if param_type == ParamType.INT32:
        return struct.unpack("<i", struct.pack("<f", wire_value))[0]
    return float(wire_value)
