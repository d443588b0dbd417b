"""PX4 custom-mode encoding (PX4-Autopilot ``src/modules/commander/px4_custom_mode.h``).

HEARTBEAT.custom_mode is a uint32: bits 0-15 reserved (0), bits 16-23 the main mode, bits
24-31 the sub mode. DO_SET_MODE carries the same two numbers as param2 (main) and param3 (sub),
with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED (1) in param1.
"""

from __future__ import annotations

from enum import IntEnum

MAIN_MODE_SHIFT = 16
SUB_MODE_SHIFT = 24


class MainMode(IntEnum):
    """PX4_CUSTOM_MAIN_MODE."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7
    RATTITUDE_LEGACY = 8
    SIMPLE = 9
    TERMINATION = 10


class AutoSubMode(IntEnum):
    """PX4_CUSTOM_SUB_MODE_AUTO (sub mode when main mode is AUTO)."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6
    RTGS = 7
    FOLLOW_TARGET = 8
    PRECLAND = 9
    VTOL_TAKEOFF = 10


class PosctlSubMode(IntEnum):
    """PX4_CUSTOM_SUB_MODE_POSCTL (sub mode when main mode is POSCTL)."""

    POSCTL = 0
    ORBIT = 1
    SLOW = 2


def encode_custom_mode(main: int, sub: int = 0) -> int:
    """HEARTBEAT.custom_mode for a main and sub mode."""
    if not 0 <= int(main) <= 0xFF or not 0 <= int(sub) <= 0xFF:
        raise ValueError(f"main/sub mode out of range: {main}, {sub}")
    return (int(main) << MAIN_MODE_SHIFT) | (int(sub) << SUB_MODE_SHIFT)


def decode_custom_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) from HEARTBEAT.custom_mode, as plain ints (they may be unknown values)."""
    value = int(custom_mode) & 0xFFFFFFFF
    return (value >> MAIN_MODE_SHIFT) & 0xFF, (value >> SUB_MODE_SHIFT) & 0xFF


class FlightMode(IntEnum):
    """Named PX4 flight modes; each value *is* the encoded HEARTBEAT.custom_mode."""

    MANUAL = MainMode.MANUAL << MAIN_MODE_SHIFT
    ALTCTL = MainMode.ALTCTL << MAIN_MODE_SHIFT
    POSCTL = MainMode.POSCTL << MAIN_MODE_SHIFT
    ACRO = MainMode.ACRO << MAIN_MODE_SHIFT
    OFFBOARD = MainMode.OFFBOARD << MAIN_MODE_SHIFT
    STABILIZED = MainMode.STABILIZED << MAIN_MODE_SHIFT
    TERMINATION = MainMode.TERMINATION << MAIN_MODE_SHIFT
    AUTO_READY = (MainMode.AUTO << MAIN_MODE_SHIFT) | (AutoSubMode.READY << SUB_MODE_SHIFT)
    AUTO_TAKEOFF = (MainMode.AUTO << MAIN_MODE_SHIFT) | (AutoSubMode.TAKEOFF << SUB_MODE_SHIFT)
    AUTO_LOITER = (MainMode.AUTO << MAIN_MODE_SHIFT) | (AutoSubMode.LOITER << SUB_MODE_SHIFT)
    AUTO_MISSION = (MainMode.AUTO << MAIN_MODE_SHIFT) | (AutoSubMode.MISSION << SUB_MODE_SHIFT)
    AUTO_RTL = (MainMode.AUTO << MAIN_MODE_SHIFT) | (AutoSubMode.RTL << SUB_MODE_SHIFT)
    AUTO_LAND = (MainMode.AUTO << MAIN_MODE_SHIFT) | (AutoSubMode.LAND << SUB_MODE_SHIFT)
    AUTO_FOLLOW_TARGET = (MainMode.AUTO << MAIN_MODE_SHIFT) | (AutoSubMode.FOLLOW_TARGET << SUB_MODE_SHIFT)
    POSCTL_ORBIT = (MainMode.POSCTL << MAIN_MODE_SHIFT) | (PosctlSubMode.ORBIT << SUB_MODE_SHIFT)

    @property
    def main(self) -> MainMode:
        return MainMode(decode_custom_mode(self.value)[0])

    @property
    def sub(self) -> int:
        return decode_custom_mode(self.value)[1]


def flight_mode_from_custom(custom_mode: int) -> FlightMode | None:
    """The named mode for a HEARTBEAT.custom_mode (or DO_SET_MODE main/sub), None if unknown.

    Main modes without sub modes (everything but AUTO and POSCTL) ignore the sub byte; POSCTL
    keeps its ORBIT sub mode (PX4 reports Orbit as POSCTL/ORBIT) and reads any other sub mode as
    plain POSCTL; AUTO with sub mode 0 is not a mode.
    """
    main, sub = decode_custom_mode(custom_mode)
    if main == MainMode.POSCTL:
        sub = sub if sub == PosctlSubMode.ORBIT else 0
    elif main != MainMode.AUTO:
        sub = 0
    try:
        return FlightMode(encode_custom_mode(main, sub))
    except ValueError:
        return None
