"""px4_contract: mode encoding, port table, parameter encoding."""

from __future__ import annotations

import math

import pytest

from px4_contract import (
    DEFAULT_HOME,
    PARAMS_BY_NAME,
    AutoSubMode,
    FlightMode,
    Home,
    MainMode,
    ParamType,
    decode_custom_mode,
    decode_param_value,
    encode_custom_mode,
    encode_param_value,
    flight_mode_from_custom,
    sitl_ports,
)


def test_mode_bits_match_px4_layout() -> None:
    assert FlightMode.OFFBOARD == 6 << 16
    assert FlightMode.AUTO_LOITER == (4 << 16) | (3 << 24)
    assert decode_custom_mode(FlightMode.AUTO_LAND) == (MainMode.AUTO, AutoSubMode.LAND)
    assert encode_custom_mode(MainMode.AUTO, AutoSubMode.RTL) == FlightMode.AUTO_RTL


@pytest.mark.parametrize("mode", list(FlightMode))
def test_mode_round_trip(mode: FlightMode) -> None:
    assert flight_mode_from_custom(int(mode)) is mode
    assert flight_mode_from_custom(encode_custom_mode(mode.main, mode.sub)) is mode


def test_unknown_modes() -> None:
    assert flight_mode_from_custom(encode_custom_mode(MainMode.AUTO, 0)) is None
    assert flight_mode_from_custom(encode_custom_mode(200, 0)) is None
    assert flight_mode_from_custom(encode_custom_mode(MainMode.POSCTL, 2)) is FlightMode.POSCTL


def test_port_table_as_px4_rc_mavlink() -> None:
    p0 = sitl_ports(0)
    assert (p0.sysid, p0.api_local, p0.api_remote, p0.gcs_local, p0.gcs_remote) == (1, 14580, 14540, 18570, 14550)
    p9 = sitl_ports(9)
    assert p9.api_remote == 14549
    p11 = sitl_ports(11)
    assert (p11.sysid, p11.api_local, p11.api_remote, p11.gcs_local) == (12, 14591, 14549, 18581)
    assert sitl_ports(11, unique_ports=True).api_remote == 14551
    assert sitl_ports(3, offset=100).api_remote == 14643


@pytest.mark.parametrize("value", [0, 1, 7, 250, -1, 2**31 - 1, -(2**31)])
def test_int32_bytewise_round_trip(value: int) -> None:
    wire = encode_param_value(value, ParamType.INT32)
    assert decode_param_value(wire, ParamType.INT32) == value


def test_int32_is_bytewise_not_converted() -> None:
    assert encode_param_value(1, ParamType.INT32) != 1.0
    assert math.isclose(encode_param_value(2.5, ParamType.REAL32), 2.5)


def test_params_and_home() -> None:
    for name in ("MAV_SYS_ID", "MIS_TAKEOFF_ALT", "COM_OF_LOSS_T", "COM_OBL_RC_ACT", "NAV_DLL_ACT",
                 "COM_DISARM_LAND", "COM_DISARM_PRFLT", "GF_MAX_HOR_DIST", "GF_MAX_VER_DIST", "GF_ACTION"):
        assert name in PARAMS_BY_NAME
        assert len(name) <= 16
    assert Home.parse("47.397742, 8.545594, 488") == DEFAULT_HOME
    with pytest.raises(ValueError, match="expected LAT,LON,ALT, got '1,2'"):
        Home.parse("1,2")


def test_a_mission_item_crosses_the_wire_as_one_shape() -> None:
    """The GCS packs a px4_contract MissionItem, the vehicle reads the same MissionItem back (seq
    and plan type as sent): one definition of the fields on both sides."""
    import dataclasses

    from pymavlink.dialects.v20 import common as mavlink

    from gcs.link.mission import _item_msg
    from px4_contract.mavlink_enums import MavCmd, MavFrame, MavMissionType
    from px4_contract.mission import MissionItem
    from vehicles.mission_service import _item_from

    item = MissionItem(MavCmd.NAV_WAYPOINT, MavFrame.GLOBAL_RELATIVE_ALT_INT, param1=2.0, param4=90.0,
                       x=473977420, y=85455940, z=12.5)
    sent = _item_msg(3, 7, item, int(MavMissionType.FENCE))
    wire = sent.pack(mavlink.MAVLink(None, srcSystem=245, srcComponent=190))
    (got,) = mavlink.MAVLink(None).parse_buffer(wire)
    assert _item_from(got) == dataclasses.replace(item, seq=7, mission_type=int(MavMissionType.FENCE))
