"""``swarmgcs console --connect --headless``: a sysid heard from two addresses is an alarm in
swarmgcs.log (the word duplicate and the sysid) and the id is never commanded, with no terminal."""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path

import pytest
from test_console_waves import RogueHeartbeats

from vehicles.fleet import Fleet, FleetConfig

pytestmark = pytest.mark.slow


async def test_headless_connect_flags_a_duplicate_sysid(tmp_path: Path, port_offset: int) -> None:
    run_dir = tmp_path / "run"
    async with Fleet(FleetConfig(count=1, model="point", port_offset=port_offset, bind_host="127.0.0.1")) as fleet:
        await fleet.wait_ready(timeout_s=60.0)
        rogue = RogueHeartbeats(1, 14540 + port_offset)
        rogue.start()
        try:
            proc = await asyncio.create_subprocess_exec(
                str(Path(sys.executable).parent / "swarmgcs"), "console", "--connect", "--expect", "1",
                "--headless", "25", "--operator", "none", "--on-quit", "none", "--port-offset", str(port_offset),
                "--out", str(run_dir), stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
            async with asyncio.timeout(120.0):  # "it comes up at all" and runs its 12 s
                out, err = await proc.communicate()
        finally:
            rogue.stop()
        assert proc.returncode == 0, (out.decode(), err.decode())
        log = (run_dir / "swarmgcs.log").read_text()
        lines = [line for line in log.splitlines() if "duplicate" in line]
        assert any("vehicle 1:" in line and "sysid 1" in line and "WARNING" in line for line in lines), (
            log[-3000:], err.decode()[-2000:])
        assert not fleet.vehicle(1).commander.armed  # never commanded
