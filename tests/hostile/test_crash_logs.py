"""Logs survive a crash: a GCS process (``gcs.chaos.gcs_child``) flies two vehicles while writing
its tlogs and the side-car tick log, and is killed with SIGKILL mid-flight. Both logs must read
back up to the last complete record: every complete record valid, at most one cut record at
the end, and pymavlink's own tlog reader (mavutil: test code only) reads them too.
"""

from __future__ import annotations

import json
from pathlib import Path

from gcs.chaos.logcheck import check_ticks, check_tlog
from gcs.chaos.procs import gcs_child
from gcs.chaos.rig import REF
from px4_contract import Home
from vehicles.fleet import Fleet as VehicleFleet
from vehicles.fleet import FleetConfig

K = 4.0


async def test_tlog_and_tick_log_readable_after_kill_9(tmp_path: Path, port_offset: int) -> None:
    offset = port_offset
    cfg = FleetConfig(count=2, model="point", speed_factor=K, port_offset=offset, bind_host="127.0.0.1",
                      home=Home(REF.lat_deg, REF.lon_deg, REF.alt_m))
    async with VehicleFleet(cfg) as vehicles:
        await vehicles.wait_ready(timeout_s=60.0)
        child = gcs_child({"n": 2, "model": "point", "speed_factor": K, "offset": offset, "fly_s": 4.0,
                           "out_dir": str(tmp_path)})
        try:
            await child.start(timeout_s=120.0)
            assert vehicles.vehicle(1).commander.armed  # it really was flying them
            child.kill()
            assert await child.proc.wait() == -9  # type: ignore[union-attr]
        finally:
            child.kill()
            await child.stop()
    tlogs = sorted((tmp_path / "tlogs").glob("*.tlog"))
    assert [p.name for p in tlogs] == ["sysid_001.tlog", "sysid_002.tlog"]
    for path in tlogs:
        c = check_tlog(path)
        assert c.intact and c.records > 200, c
        assert c.tail_bytes < 8 + 280, c  # at most one record cut by the kill
        from pymavlink import mavutil
        log = mavutil.mavlink_connection(str(path))
        kinds: set[str] = set()
        n = 0
        while (msg := log.recv_match()) is not None:
            kinds.add(msg.get_type())
            n += 1
        assert n >= c.records * 0.99 and {"HEARTBEAT", "COMMAND_ACK", "SET_POSITION_TARGET_LOCAL_NED"} <= kinds
    ticks = check_ticks(tmp_path / "ticks.jsonl")
    assert ticks.intact and ticks.records > 20, ticks
    lines = (tmp_path / "ticks.jsonl").read_bytes().split(b"\n")
    last = json.loads(lines[ticks.records - 1])
    assert last["tick"] == ticks.records - 1 and last["member"] == [True, True]


def test_check_tlog_finds_the_cut_record_wherever_the_file_ends(tmp_path: Path) -> None:
    from pymavlink.dialects.v20 import common as mavlink

    from gcs.link.tlog import TlogWriter
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    w = TlogWriter(tmp_path)
    for k in range(50):
        w.write(1, 1_700_000_000_000_000 + k, mavlink.MAVLink_local_position_ned_message(k, 1, 2, 3, 0, 0, 0).pack(mav))
    w.close()
    full = w.path_for(1).read_bytes()
    rec = len(full) // 50
    for cut in (len(full), len(full) - 1, len(full) - rec + 3, len(full) - rec + 8, 7):
        p = tmp_path / f"cut{cut}.tlog"
        p.write_bytes(full[:cut])
        c = check_tlog(p)
        assert c.intact and c.records == cut // rec and c.tail_bytes == cut % rec, (cut, c)
    damaged = bytearray(full)
    damaged[rec * 10 + 20] ^= 0xFF
    p = tmp_path / "damaged.tlog"
    p.write_bytes(bytes(damaged))
    assert not check_tlog(p).intact
