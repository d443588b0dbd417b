"""Proof, not only ACK: an autopilot that ACKs ACCEPTED but never changes state is a failure,
named per vehicle; one that does change is confirmed with the time it took (scripted peers)."""

from __future__ import annotations

import math

from gcs.chaos.scripted_peer import ScriptedPeer

from gcs.clock import RealClock
from gcs.link import Link, LinkConfig
from gcs.loop import actions
from px4_contract import FlightMode

from test_link_scripted import FAST, REF, config, peer


class AcksButIgnores(ScriptedPeer):
    """ACCEPTED for every command, and then does nothing (a vehicle whose commander is stuck)."""

    def _on_command(self, msg) -> None:
        mode, armed = self.custom_mode, self.armed
        super()._on_command(msg)
        self.custom_mode, self.armed = mode, armed


async def test_accepted_without_the_state_change_is_a_failure() -> None:
    async with Link(config(), clock=RealClock(FAST), reference=REF) as link:
        good = await peer(link, 1)
        stuck = AcksButIgnores(2, link.ports[0], origin=REF)
        await stuck.start()
        try:
            await link.wait_for_vehicles(sysids=[1, 2], timeout_s=8.0)
            result = await actions.hold_all(link, [1, 2])
            rows = {r.sysid: r for r in result.rows}
            assert rows[1].ok and rows[1].outcome == "confirmed" and rows[1].proof == "mode AUTO_LOITER"
            assert rows[1].sent_s <= rows[1].ack_s <= rows[1].proof_s
            assert not rows[2].ok and rows[2].outcome == "not_confirmed", rows[2]
            assert "ACCEPTED, but no mode AUTO_LOITER within" in rows[2].detail and "mode POSCTL" in rows[2].detail
            assert math.isnan(rows[2].proof_s) and math.isfinite(rows[2].ack_s)
            assert good.custom_mode == FlightMode.AUTO_LOITER and stuck.custom_mode == FlightMode.POSCTL
            assert not result.ok and "sysid 2: not_confirmed" in result.describe()
            assert math.isfinite(result.send_skew_s) and math.isfinite(result.ack_skew_s)
            armed = await actions.arm_all(link, [1, 2])
            assert [r.ok for r in armed.rows] == [True, False] and armed.rows[1].proof == "armed"
        finally:
            good.close()
            stuck.close()


async def test_commands_to_a_target_go_out_together() -> None:
    """Eight vehicles, one fan-out: every first send within a few ms of each other (concurrent, not
    one vehicle after another's ACK), which the result's send skew records."""
    async with Link(LinkConfig(host="127.0.0.1", api_ports=(0,), gcs_port=None), clock=RealClock(1.0),
                    reference=REF) as link:
        peers = [await peer(link, s) for s in range(1, 9)]
        try:
            await link.wait_for_vehicles(sysids=range(1, 9), timeout_s=8.0)
            result = await actions.arm_all(link, list(range(1, 9)))
            assert result.ok, result.describe()
            ack_after = [r.ack_after_s for r in result.rows]
            # sequential sends would spread the first sends by at least the ACK round trips before them
            assert result.send_skew_s < sum(ack_after), (result.send_skew_s, ack_after)
            assert "send skew" in result.describe() and "ACK skew" in result.describe()
        finally:
            for p in peers:
                p.close()


class IgnoresParamSets(ScriptedPeer):
    """Drops its first ``drop`` PARAM_SETs (a vehicle busy or out of reach for a while)."""

    def __init__(self, *args, drop: int, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.drop = drop
        self.param_sets = 0

    def datagram_received(self, data: bytes, addr: tuple[str, int]) -> None:
        from pymavlink.dialects.v20 import common as mavlink
        msgs = mavlink.MAVLink(None).parse_buffer(data) or []
        if any(m.get_msgId() == mavlink.MAVLINK_MSG_ID_PARAM_SET for m in msgs):
            self.param_sets += 1
            if self.param_sets <= self.drop:
                return
        super().datagram_received(data, addr)


async def test_batch_parameters_retry_only_the_failures() -> None:
    from gcs.loop.batch import set_params
    async with Link(config(command_attempts=1), clock=RealClock(FAST), reference=REF) as link:
        peers = [IgnoresParamSets(s, link.ports[0], origin=REF, drop=1 if s == 2 else 0) for s in (1, 2, 3)]
        for p in peers:
            await p.start()
        try:
            await link.wait_for_vehicles(sysids=[1, 2, 3], timeout_s=8.0)
            result = await set_params(link, [1, 2, 3], {"MPC_XY_VEL_MAX": 7.0}, rounds=3)
            assert result.ok, result.describe()
            assert [r.attempts for r in result.rows] == [1, 2, 1]  # sysid 2 in round 2, the others once
            assert [p.param_sets for p in peers] == [1, 2, 1]  # nothing sent twice to a vehicle that took it
            assert all(p.params["MPC_XY_VEL_MAX"] == 7.0 for p in peers)
            assert "(round 2)" in result.rows[1].detail
            failed = await set_params(link, [4], {"MPC_XY_VEL_MAX": 7.0}, rounds=2)  # never heard
            assert not failed.ok and failed.rows[0].attempts == 2
        finally:
            for p in peers:
                p.close()
