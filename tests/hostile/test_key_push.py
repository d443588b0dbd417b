"""SETUP_SIGNING on the vehicles and ``swarmgcs keys push`` (issue 20, item 6), as PX4 takes it
(docs.px4.io "MAVLink Message Signing"): a new key set on a target over a link that is already
signed, proven by the vehicles' own frames verifying under the new key; the other vehicles keep
the old key; an unsigned SETUP_SIGNING to a signed vehicle and one sent while armed are refused;
first provisioning unsigned; an all-zero key turns signing off."""

from __future__ import annotations

import asyncio
import dataclasses
import os
import socket
import subprocess
import sys
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from gcs.link import Link, LinkConfig, MavResult, SigningConfig
from gcs.link.keypush import push_key, setup_signing
from px4_contract import sitl_ports
from vehicles.fleet import Fleet, FleetConfig

K1, K2 = bytes(range(32)), bytes(range(100, 132))


def _config(port_offset: int) -> LinkConfig:
    return LinkConfig(host="127.0.0.1", port_offset=port_offset)


async def _arm(config: LinkConfig, signing: SigningConfig | None, sysid: int) -> bool:
    """Whether a link with ``signing`` hears ``sysid`` and gets an ACCEPTED arm from it."""
    async with Link(dataclasses.replace(config, signing=signing)) as link:
        try:
            await link.wait_for_vehicles(sysids=[sysid], timeout_s=3.0)
        except TimeoutError:
            return False
        result = await link.arm(sysid)
        if result.mav_result == MavResult.ACCEPTED:
            await link.disarm(sysid, force=True)
        return result.mav_result == MavResult.ACCEPTED


def test_push_rotates_the_target_only_over_the_signed_link(port_offset: int) -> None:
    async def body():
        cfg = _config(port_offset)
        async with Fleet(FleetConfig(count=3, model="point", port_offset=port_offset, bind_host="127.0.0.1",
                                     signing_key=K1)) as fleet:
            await fleet.wait_ready(timeout_s=30.0)
            result = await push_key(cfg, K2, current=SigningConfig(K1), target="1-2", expect=3, hear_s=10.0)
            assert result.heard == [1, 2, 3] and result.targets == [1, 2] and result.confirmed == [1, 2], result
            assert [v.signing_key for v in fleet.vehicles] == [K2, K2, K1]
            assert fleet.vehicle(1).signing_log == ["signing key set"]
            assert await _arm(cfg, SigningConfig(K2), 1)           # the new key commands it ...
            assert not await _arm(cfg, SigningConfig(K1), 2)       # ... the old one no longer does
            assert await _arm(cfg, SigningConfig(K1), 3)           # the vehicle left out keeps K1
            # an all-zero key (signed with the current one) turns signing off
            off = await push_key(cfg, bytes(32), current=SigningConfig(K2), target="1", hear_s=3.0)
            assert off.confirmed == [1] and fleet.vehicle(1).signing_key is None
    asyncio.run(body())


def test_unsigned_or_armed_setup_signing_is_refused(port_offset: int) -> None:
    async def body():
        cfg = _config(port_offset)
        async with Fleet(FleetConfig(count=2, model="point", port_offset=port_offset, bind_host="127.0.0.1",
                                     signing_key=K1)) as fleet:
            await fleet.wait_ready(timeout_s=30.0)
            v1 = fleet.vehicle(1)
            # a rogue on the same host sends an unsigned SETUP_SIGNING straight to vehicle 1's API port
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                rogue = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
                bad_before = fleet.counters[v1.slot].bad_signature
                sock.sendto(setup_signing(1, K2, 0).pack(rogue), ("127.0.0.1", sitl_ports(0, offset=port_offset).api_local))
                await asyncio.sleep(0.3)  # the datagram's way over loopback; nothing to wait on (no answer exists)
            finally:
                sock.close()
            assert v1.signing_key == K1 and fleet.counters[v1.slot].bad_signature > bad_before
            # armed: refused, as PX4 refuses it
            v1.commander.arm(fleet.sim_t, v1.pos().copy(), v1.yaw())
            result = await push_key(cfg, K2, current=SigningConfig(K1), target="1", hear_s=3.0, confirm_s=3.0)
            assert result.confirmed == [] and result.missing == [1] and v1.signing_key == K1
            assert "SETUP_SIGNING refused: armed" in v1.signing_log
    asyncio.run(body())


def test_first_provisioning_is_taken_unsigned(port_offset: int) -> None:
    async def body():
        cfg = _config(port_offset)
        async with Fleet(FleetConfig(count=1, model="point", port_offset=port_offset, bind_host="127.0.0.1")) as bare:
            await bare.wait_ready(timeout_s=30.0)
            first = await push_key(cfg, K2, current=None, target="all", expect=1, hear_s=5.0)
            assert first.confirmed == [1] and bare.vehicle(1).signing_key == K2
    asyncio.run(body())


def test_keys_push_cli_bad_input_exits_2_with_one_line(tmp_path: Path) -> None:
    def keys(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "apps.cli", "keys", "push", *args], capture_output=True,
                              text=True, timeout=60, check=False)
    short = tmp_path / "short.key"
    short.write_bytes(os.urandom(16))
    for args in ([str(tmp_path / "missing.key")], [str(short)]):
        r = keys(*args)
        assert r.returncode == 2 and r.stderr.count("\n") == 1, (args, r.stderr)
    good = tmp_path / "good.key"
    good.write_bytes(os.urandom(32))
    r = keys(str(good), "--target", "1-x", "--hear-s", "0.5", "--port-offset", "29000")
    assert r.returncode == 2 and "--target" in r.stderr and r.stderr.count("\n") == 1, r.stderr
