"""Parameters: PARAM_REQUEST_READ / PARAM_SET answered by PARAM_VALUE, values in PX4's bytewise
encoding (``px4_contract``), bounded re-sends."""

from __future__ import annotations

from collections.abc import Callable

from gcs.clock import clock_timeout
from gcs.link.codec import MAVLinkMessage, mavlink
from gcs.link.core import LinkCore
from gcs.link.enums import MavComponent, MsgId
from px4_contract import PARAMS_BY_NAME, ParamType, decode_param_value, encode_param_value

__all__ = ["Params"]


class Params:
    def __init__(self, core: LinkCore) -> None:
        self._core = core

    async def param_get(self, sysid: int, name: str, *, timeout_s: float | None = None) -> float | int:
        """The value of parameter ``name`` (decoded with PX4's bytewise encoding)."""
        return await self._exchange(sysid, name, lambda: mavlink.MAVLink_param_request_read_message(
            sysid, MavComponent.AUTOPILOT1, name.encode("ascii"), -1), timeout_s,
            f"no PARAM_VALUE for {name} from sysid {sysid}")

    async def param_set(self, sysid: int, name: str, value: float, param_type: ParamType | None = None, *,
                        timeout_s: float | None = None) -> float | int:
        """Set a parameter; returns the value the vehicle echoes (which may differ if it clamps)."""
        rec, why = self._core.commandable(sysid)
        if rec is None:
            raise LookupError(why)
        if param_type is None:
            spec = PARAMS_BY_NAME.get(name)
            param_type = spec.type if spec is not None else ParamType.REAL32
        wire = encode_param_value(value, param_type)
        ptype = int(param_type)
        return await self._exchange(sysid, name, lambda: mavlink.MAVLink_param_set_message(
            sysid, MavComponent.AUTOPILOT1, name.encode("ascii"), wire, ptype), timeout_s,
            f"no PARAM_VALUE echo for {name} from sysid {sysid}")

    async def _exchange(self, sysid: int, name: str, request: Callable[[], MAVLinkMessage],
                        timeout_s: float | None, why_not: str) -> float | int:
        core = self._core
        rec, why = core.commandable(sysid)
        if rec is None:
            raise LookupError(why)
        timeout_s = core.ack_timeout(timeout_s)
        with core.expect(sysid, MsgId.PARAM_VALUE, lambda m: m.param_id == name) as inbox:
            for _ in range(core.config.command_attempts):
                core.send(rec, request())
                try:
                    msg = await clock_timeout(core.clock, inbox.get(), timeout_s)
                except TimeoutError:
                    continue
                return decode_param(msg.param_value, msg.param_type)
        raise TimeoutError(why_not)


def decode_param(wire: float, param_type: int) -> float | int:
    try:
        return decode_param_value(wire, ParamType(param_type))
    except ValueError:
        return float(wire)
