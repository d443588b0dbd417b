"""MAVLink-2 signing with the vehicles' key file, and the verbs the flights do not use."""

from __future__ import annotations

from pathlib import Path

import pytest
from loop_helpers import ENV, MILLING, TUNING, gcs_config

from gcs.link import CommandOutcome, SigningConfig
from gcs.loop import Gcs
from px4_contract import FlightMode
from vehicles.fleet import Fleet as VehicleFleet
from vehicles.fleet import FleetConfig

KEY = bytes(range(32))


async def test_signed_link_commands_a_signed_vehicle_and_unsigned_is_refused(tmp_path: Path, port_offset: int) -> None:
    key_file = tmp_path / "swarm.key"
    key_file.write_bytes(KEY)
    offset, k = port_offset, 4.0
    cfg = FleetConfig(count=1, model="point", speed_factor=k, port_offset=offset, bind_host="127.0.0.1",
                      signing_key=KEY)
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=60.0)
        signed = gcs_config(offset, k, signing=SigningConfig.from_key_file(key_file))
        async with Gcs.open(signed, params=MILLING, environment=ENV, tuning=TUNING) as gcs:
            await gcs.wait_for_vehicles(1, timeout_s=10.0)
            r = await gcs.arm_all()
            assert r.ok, r.describe()
            assert vehicles.vehicle(1).commander.armed
            r = await gcs.link.disarm(1)
            assert r.ok
        # the same vehicle ignores an unsigned GCS (heartbeats pass unsigned, commands do not)
        unsigned = gcs_config(offset, k, command_attempts=2)
        async with Gcs.open(unsigned, params=MILLING, environment=ENV, tuning=TUNING) as gcs:
            await gcs.link.wait_for_vehicles(sysids=[1], timeout_s=10.0)
            r = await gcs.link.arm(1)
            assert r.outcome in (CommandOutcome.TIMEOUT, CommandOutcome.NOT_SENT)
            assert not vehicles.vehicle(1).commander.armed


def test_key_file_must_hold_32_bytes(tmp_path: Path) -> None:
    bad = tmp_path / "short.key"
    bad.write_bytes(b"123")
    with pytest.raises(ValueError, match="32-byte"):
        SigningConfig.from_key_file(bad)
    hexkey = tmp_path / "hex.key"
    hexkey.write_text(KEY.hex() + "\n")
    assert SigningConfig.from_key_file(hexkey).secret_key == KEY


async def test_hold_rtl_and_kill_need_what_they_need(port_offset: int) -> None:
    offset, k = port_offset, 4.0
    cfg = FleetConfig(count=2, model="point", speed_factor=k, port_offset=offset, bind_host="127.0.0.1")
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=60.0)
        async with Gcs.open(gcs_config(offset, k), params=MILLING, environment=ENV, tuning=TUNING) as gcs:
            await gcs.wait_for_vehicles(2, timeout_s=10.0)
            for step in (gcs.arm_all, lambda: gcs.takeoff_all(4.0), gcs.start_swarm):
                r = await step()
                assert r.ok, r.describe()
            r = await gcs.hold_all([1])
            assert r.ok and r.rows[0].sysid == 1
            assert await gcs.link.wait_for_state(1, lambda rec: rec.flight_mode == FlightMode.AUTO_LOITER, 3.0)
            snap = gcs.snapshot()
            assert snap is not None and 1 not in snap.fleet.sysid[snap.members]
            r = await gcs.rtl_all([2])
            assert r.ok and await gcs.link.wait_for_state(2, lambda rec: rec.flight_mode == FlightMode.AUTO_RTL, 3.0)
            with pytest.raises(PermissionError, match="kill_all drops the vehicles out of the sky"):
                await gcs.kill_all(confirm=False)
            assert all(vehicles.vehicle(s).commander.armed for s in (1, 2))
            r = await gcs.kill_all(confirm=True)
            assert r.ok, r.describe()
            assert not any(vehicles.vehicle(s).commander.armed for s in (1, 2))
