"""What PX4-like vehicles and the GCS link agree on, outside the MAVLink wire itself.

A stdlib-only leaf: PX4 custom-mode encoding, the SITL port table, the default home, the
parameter table (names, types, defaults, PX4's bytewise int32 encoding), the MAVLink enum values
both sides use (``mavlink_enums``) and the mission item (``mission.MissionItem``). Both ``vehicles/`` and
``gcs/link`` import this; it imports neither.
"""

from px4_contract.home import DEFAULT_HOME, Home
from px4_contract.modes import (
    AutoSubMode,
    FlightMode,
    MainMode,
    PosctlSubMode,
    decode_custom_mode,
    encode_custom_mode,
    flight_mode_from_custom,
)
from px4_contract.params import (
    PARAMS,
    PARAMS_BY_NAME,
    DllAction,
    GeofenceAction,
    OffboardLossAction,
    ParamSpec,
    ParamType,
    decode_param_value,
    encode_param_value,
)
from px4_contract.ports import (
    API_LOCAL_BASE,
    API_REMOTE_BASE,
    API_REMOTE_SHARED,
    GCS_LOCAL_BASE,
    GCS_REMOTE,
    SitlPorts,
    sitl_ports,
    sysid_for_instance,
)

__all__ = [
    "API_LOCAL_BASE",
    "API_REMOTE_BASE",
    "API_REMOTE_SHARED",
    "DEFAULT_HOME",
    "GCS_LOCAL_BASE",
    "GCS_REMOTE",
    "PARAMS",
    "PARAMS_BY_NAME",
    "AutoSubMode",
    "DllAction",
    "FlightMode",
    "GeofenceAction",
    "Home",
    "MainMode",
    "OffboardLossAction",
    "ParamSpec",
    "ParamType",
    "PosctlSubMode",
    "SitlPorts",
    "decode_custom_mode",
    "decode_param_value",
    "encode_custom_mode",
    "encode_param_value",
    "flight_mode_from_custom",
    "sitl_ports",
    "sysid_for_instance",
]
