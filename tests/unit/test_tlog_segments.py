"""The tlog writer's segments and disk budget (gcs/link/tlog.py): each segment is a whole tlog
that pymavlink reads, nothing is lost between segments, the budget deletes the oldest closed
segments first and never a file being written, and bad sizes are refused."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gcs.chaos.logcheck import check_tlog
from gcs.link import LinkConfig
from gcs.link.tlog import TlogWriter
from gcs.loop.link_options import add_tlog_arguments, tlog_options

T0_US = 1_700_000_000_000_000


def _frames(sysid: int, n: int) -> list[bytes]:
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    # every field non-zero, so that MAVLink 2 trims no payload byte: all records are the same length
    return [mavlink.MAVLink_local_position_ned_message(k, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0).pack(mav) for k in range(n)]


def _read_positions(path: Path) -> list[int]:
    log = mavutil.mavlink_connection(str(path))
    out = []
    while (m := log.recv_match(type="LOCAL_POSITION_NED")) is not None:
        out.append(int(m.time_boot_ms))
    return out


def test_segments_are_whole_tlogs_in_order_and_lose_nothing(tmp_path: Path) -> None:
    frames = _frames(1, 300)
    record = 8 + len(frames[0])
    w = TlogWriter(tmp_path, segment_bytes=100 * record)  # 100 records a segment
    for k, f in enumerate(frames):
        w.write(1, T0_US + k, f)
    w.close()
    names = sorted(p.name for p in tmp_path.glob("*.tlog"))
    # 300 records: three full segments closed; the third rotation leaves an empty file not yet opened
    assert names == ["sysid_001.0001.tlog", "sysid_001.0002.tlog", "sysid_001.0003.tlog"], names
    assert w.segments_closed == 3 and w.segments_deleted == 0
    seen: list[int] = []
    for name in names:
        c = check_tlog(tmp_path / name)
        assert c.intact and c.records == 100 and c.tail_bytes == 0, (name, c)
        seen += _read_positions(tmp_path / name)
    assert seen == list(range(300))  # every record, once, in order across the segments


def test_the_budget_deletes_the_oldest_closed_segments_of_any_vehicle_and_never_an_open_file(tmp_path: Path) -> None:
    a, b = _frames(1, 1000), _frames(2, 1000)
    record = 8 + len(a[0])
    segment = 50 * record
    w = TlogWriter(tmp_path, segment_bytes=segment, budget_bytes=5 * segment)
    for k in range(1000):
        w.write(1, T0_US + k, a[k])
        if k % 2 == 0:
            w.write(2, T0_US + k, b[k])  # vehicle 2 writes half as fast
        assert w.total_bytes() <= 5 * segment + 2 * segment  # the closed ones within budget, plus two open files
    w.flush()
    on_disk = sum(p.stat().st_size for p in tmp_path.glob("*.tlog"))
    assert on_disk == w.total_bytes() <= 5 * segment
    kept = sorted(p.name for p in tmp_path.glob("sysid_*.*.tlog"))
    # 20 segments of vehicle 1 and 10 of vehicle 2 were closed; what is left are the newest
    assert w.segments_closed == 30 and w.segments_deleted == 30 - len(kept)
    assert "sysid_001.0020.tlog" in kept and "sysid_001.0001.tlog" not in kept and "sysid_002.0001.tlog" not in kept
    assert w.bytes_deleted == w.segments_deleted * segment
    # the newest segments survive whole: vehicle 1's last closed segment holds records 950..999
    assert _read_positions(tmp_path / "sysid_001.0020.tlog") == list(range(950, 1000))
    w.close()


def test_a_budget_below_the_open_files_keeps_just_the_open_files(tmp_path: Path) -> None:
    frames = _frames(1, 120)
    record = 8 + len(frames[0])
    w = TlogWriter(tmp_path, segment_bytes=40 * record, budget_bytes=10 * record)
    for k, f in enumerate(frames[:110]):
        w.write(1, T0_US + k, f)
    w.flush()
    assert [p.name for p in tmp_path.glob("*.tlog")] == ["sysid_001.tlog"]  # both closed segments deleted
    assert w.segments_deleted == 2 and check_tlog(w.path_for(1)).records == 30
    w.close()


def test_a_second_run_in_the_same_directory_numbers_on_and_counts_the_old_segments(tmp_path: Path) -> None:
    frames = _frames(3, 100)
    record = 8 + len(frames[0])
    first = TlogWriter(tmp_path, segment_bytes=30 * record)
    for k, f in enumerate(frames[:70]):
        first.write(3, T0_US + k, f)
    first.close()
    old = tmp_path / "sysid_003.0001.tlog"
    os.utime(old, (1, 1))  # the oldest on disk
    second = TlogWriter(tmp_path, segment_bytes=30 * record, budget_bytes=75 * record)
    assert second.total_bytes() == 60 * record  # two old segments (the open file is not reopened yet)
    for k, f in enumerate(frames[70:]):
        second.write(3, T0_US + 70 + k, f)
    second.close()
    # the first run's open file (10 records) was appended to and closed at 30 records as segment 3;
    # the budget then held 90 records of segments and deleted the oldest
    assert not old.exists() and second.segments_deleted == 1
    assert sorted(p.name for p in tmp_path.glob("*.tlog")) == ["sysid_003.0002.tlog", "sysid_003.0003.tlog",
                                                                "sysid_003.tlog"]
    assert _read_positions(tmp_path / "sysid_003.0003.tlog") == list(range(60, 90))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"segment_bytes": 0}, "segment size must be > 0"),
    ({"budget_bytes": 10}, "budget needs a segment size"),
    ({"segment_bytes": 10, "budget_bytes": -1}, "budget needs a segment size and must be > 0"),
])
def test_bad_writer_sizes_are_refused(tmp_path: Path, kwargs: dict[str, int], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        TlogWriter(tmp_path, **kwargs)


@pytest.mark.parametrize(("argv", "match"), [
    (["--tlog-budget-mb", "100"], "--tlog-budget-mb needs --tlog-segment-mb"),
    (["--tlog-segment-mb", "0"], "--tlog-segment-mb: expected a number of MB > 0, got 0.0"),
    (["--tlog-segment-mb", "nan"], "--tlog-segment-mb: expected a number of MB > 0, got nan"),
    (["--tlog-segment-mb", "8", "--tlog-budget-mb", "-5"], "--tlog-budget-mb: expected a number of MB > 0, got -5.0"),
])
def test_bad_tlog_flags_name_the_flag(argv: list[str], match: str) -> None:
    import argparse
    parser = argparse.ArgumentParser()
    add_tlog_arguments(parser)
    with pytest.raises(ValueError, match=match.replace("(", r"\(").replace(")", r"\)")):
        tlog_options(parser.parse_args(argv))
    assert tlog_options(parser.parse_args(["--tlog-segment-mb", "8", "--tlog-budget-mb", "64"])) == (8.0, 64.0)


def test_link_config_refuses_a_budget_without_segments() -> None:
    with pytest.raises(ValueError, match="tlog_budget_mb needs tlog_segment_mb"):
        LinkConfig(tlog_budget_mb=100.0)
    with pytest.raises(ValueError, match="tlog_segment_mb must be a finite number of MB > 0"):
        LinkConfig(tlog_segment_mb=float("inf"))
