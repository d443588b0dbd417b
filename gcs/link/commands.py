"""Commands: COMMAND_LONG with its COMMAND_ACK expectation registered *before* the first send,
bounded re-sends (``confirmation`` counting up), IN_PROGRESS extending the wait, a typed
:class:`CommandResult`; and the PX4 verbs built on it (mode, arm, take-off, land, RTL, hold,
terminate, message intervals)."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Sequence
from dataclasses import dataclass

from gcs.clock import clock_timeout
from gcs.link.codec import MAVLinkMessage, mavlink
from gcs.link.core import LinkCore
from gcs.link.enums import ARM_FORCE_MAGIC, CommandOutcome, MavCmd, MavComponent, MavModeFlag, MavResult, MsgId
from px4_contract import FlightMode

__all__ = ["MODE_CHANGING_COMMANDS", "CommandResult", "Commands"]

# Commands after which a vehicle may leave OFFBOARD because this GCS asked it to. While one is
# outstanding (and for a heartbeat period after its last possible ACK) leaving OFFBOARD is not
# reported as an OFFBOARD loss; a change nobody here asked for (another GCS's LAND, a failsafe)
# still is.
MODE_CHANGING_COMMANDS = frozenset({
    MavCmd.DO_SET_MODE, MavCmd.NAV_LAND, MavCmd.NAV_RETURN_TO_LAUNCH, MavCmd.NAV_TAKEOFF,
    MavCmd.DO_FLIGHTTERMINATION, MavCmd.COMPONENT_ARM_DISARM, MavCmd.DO_REPOSITION, MavCmd.DO_ORBIT,
    MavCmd.MISSION_START,
})
_HEARTBEAT_SLACK_S = 1.5  # a heartbeat period (1 Hz) and its delivery


def _keeps_offboard(command: int, p: Sequence[float]) -> bool:
    """A mode-changing command that asks for OFFBOARD itself, or arms: a vehicle that drops out of
    OFFBOARD after it did not do so on our request, and its loss must still be reported."""
    if command == MavCmd.DO_SET_MODE:
        return int(p[1]) == FlightMode.OFFBOARD.main
    return command == MavCmd.COMPONENT_ARM_DISARM and p[0] == 1.0


@dataclass(frozen=True, slots=True)
class CommandResult:
    sysid: int
    command: int
    outcome: CommandOutcome
    mav_result: MavResult | int | None = None
    attempts: int = 0
    elapsed_s: float = 0.0  # from the first send to the final ACK (or the give-up)
    detail: str = ""
    sent_s: float = math.nan  # link-clock time of the first send (NaN: never sent)

    @property
    def ok(self) -> bool:
        return self.outcome == CommandOutcome.ACCEPTED


class Commands:
    def __init__(self, core: LinkCore) -> None:
        self._core = core
        self._gate = asyncio.Semaphore(core.config.commands_in_flight)

    async def command_long(self, sysid: int, command: int, params: Sequence[float] = (), *,
                           timeout_s: float | None = None, attempts: int | None = None) -> CommandResult:
        """Send COMMAND_LONG and wait for its final COMMAND_ACK, re-sending (with an increasing
        ``confirmation``) after each ``timeout_s`` without one, ``attempts`` times in all. At most
        ``commands_in_flight`` commands are outstanding; the rest wait their turn (their timeouts
        start when they are sent)."""
        async with self._gate:
            return await self._command_long(sysid, command, params, timeout_s, attempts)

    async def _command_long(self, sysid: int, command: int, params: Sequence[float], timeout_s: float | None,
                            attempts: int | None) -> CommandResult:
        core = self._core
        clock = core.clock
        t0 = clock.now()
        rec, why = core.commandable(sysid)
        if rec is None:
            return CommandResult(sysid, int(command), CommandOutcome.NOT_SENT, detail=why)
        timeout_s = core.ack_timeout(timeout_s)
        attempts = core.config.command_attempts if attempts is None else attempts
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        our_sys, our_comp = core.config.system_id, core.config.component_id
        if command in MODE_CHANGING_COMMANDS and not _keeps_offboard(int(command), p):
            rec.mode_change_ours_until_s = max(rec.mode_change_ours_until_s,
                                               t0 + attempts * timeout_s + _HEARTBEAT_SLACK_S)
            rec.leave_requests += 1
        # a request for OFFBOARD that is accepted ends the window of every request to leave it
        # sent before it (HOLD, then OFFBOARD 2 s later: a drop after that is no doing of ours)
        asks_offboard = command == MavCmd.DO_SET_MODE and int(p[1]) == FlightMode.OFFBOARD.main
        leaves_before = rec.leave_requests

        def matches(m: MAVLinkMessage) -> bool:
            # PX4 sends every ACK on all its links: a ground station's ACK is not ours
            return (m.command == command and m.target_system in (0, our_sys)
                    and m.target_component in (0, our_comp))

        with core.expect(sysid, MsgId.COMMAND_ACK, matches) as inbox:
            for attempt in range(attempts):
                msg = mavlink.MAVLink_command_long_message(sysid, MavComponent.AUTOPILOT1, int(command), attempt, *p)
                if not core.send(rec, msg):
                    return CommandResult(sysid, int(command), CommandOutcome.NOT_SENT, attempts=attempt,
                                         detail="no link")
                deadline = clock.now() + timeout_s
                while (remaining := deadline - clock.now()) > 0:
                    try:
                        ack = await clock_timeout(clock, inbox.get(), remaining)
                    except TimeoutError:
                        break
                    try:
                        result: MavResult | int = MavResult(ack.result)
                    except ValueError:
                        result = int(ack.result)
                    if result == MavResult.IN_PROGRESS:
                        deadline = clock.now() + core.config.in_progress_timeout_s
                        continue
                    outcome = CommandOutcome.ACCEPTED if result == MavResult.ACCEPTED else CommandOutcome.REJECTED
                    if outcome == CommandOutcome.ACCEPTED and asks_offboard and rec.leave_requests == leaves_before:
                        rec.mode_change_ours_until_s = -math.inf
                    return CommandResult(sysid, int(command), outcome, result, attempt + 1, clock.now() - t0,
                                         sent_s=t0)
        return CommandResult(sysid, int(command), CommandOutcome.TIMEOUT, None, attempts, clock.now() - t0,
                             f"no COMMAND_ACK after {attempts} x {timeout_s} s", sent_s=t0)

    # ------------------------------------------------------------------ verbs
    async def set_mode(self, sysid: int, mode: FlightMode) -> CommandResult:
        return await self.command_long(sysid, MavCmd.DO_SET_MODE,
                                       (MavModeFlag.CUSTOM_MODE_ENABLED, mode.main, mode.sub))

    async def arm(self, sysid: int, *, force: bool = False) -> CommandResult:
        return await self.command_long(sysid, MavCmd.COMPONENT_ARM_DISARM, (1, ARM_FORCE_MAGIC if force else 0))

    async def disarm(self, sysid: int, *, force: bool = False) -> CommandResult:
        return await self.command_long(sysid, MavCmd.COMPONENT_ARM_DISARM, (0, ARM_FORCE_MAGIC if force else 0))

    async def takeoff(self, sysid: int, alt_amsl_m: float) -> CommandResult:
        """NAV_TAKEOFF to an altitude AMSL (PX4 reads param7 as AMSL; lat/lon NaN: here)."""
        nan = math.nan
        return await self.command_long(sysid, MavCmd.NAV_TAKEOFF, (nan, 0, 0, nan, nan, nan, alt_amsl_m))

    async def land(self, sysid: int) -> CommandResult:
        nan = math.nan
        return await self.command_long(sysid, MavCmd.NAV_LAND, (0, 0, 0, nan, nan, nan, nan))

    async def return_to_launch(self, sysid: int) -> CommandResult:
        return await self.command_long(sysid, MavCmd.NAV_RETURN_TO_LAUNCH)

    async def hold(self, sysid: int) -> CommandResult:
        return await self.set_mode(sysid, FlightMode.AUTO_LOITER)

    async def terminate(self, sysid: int) -> CommandResult:
        return await self.command_long(sysid, MavCmd.DO_FLIGHTTERMINATION, (1,))

    async def set_message_interval(self, sysid: int, msgid: int, rate_hz: float) -> CommandResult:
        """SET_MESSAGE_INTERVAL: ``rate_hz`` > 0 sets, 0 restores the default, < 0 disables."""
        interval_us = -1.0 if rate_hz < 0 else (0.0 if rate_hz == 0 else 1e6 / rate_hz)
        return await self.command_long(sysid, MavCmd.SET_MESSAGE_INTERVAL, (int(msgid), interval_us))

    async def request_message(self, sysid: int, msgid: int) -> CommandResult:
        return await self.command_long(sysid, MavCmd.REQUEST_MESSAGE, (int(msgid),))
