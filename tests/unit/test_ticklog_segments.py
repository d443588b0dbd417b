"""The tick log's segments and disk budget (gcs/loop/ticklog.py on gcs/segments.py): each
segment is a whole tick log starting at a tick, nothing is lost between segments,
``tick_log_files`` lists them in the order written, the budget deletes the oldest closed
segments and never the file being written, a second run numbers on, and bad sizes are refused."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from gcs.loop.link_options import add_ticklog_arguments, ticklog_options
from gcs.loop.ticklog import TickLog, tick_log_files
from gcs.types import Tuning

N = 4


def _write(log: TickLog, ticks: range) -> None:
    z = np.zeros((N, 3))
    for k in ticks:
        log.write(tick=k, t_s=0.1 * k, tuning=Tuning(5.0), pair=None, sysids=np.arange(1, N + 1),
                  members=np.ones(N, bool), u_ned=z + k, desired_ned=z, vel_sp_ned=z, yaw_sp_rad=np.zeros(N),
                  events=[])


def _ticks(files: list[Path]) -> list[int]:
    return [json.loads(line)["tick"] for p in files for line in p.read_text(encoding="utf-8").splitlines()]


def _line_bytes(tmp_path: Path) -> int:
    probe = TickLog(tmp_path / "probe" / "ticks.jsonl")
    _write(probe, range(100, 101))
    probe.close()
    return probe.path.stat().st_size


def test_segments_are_whole_tick_logs_in_order_and_lose_nothing(tmp_path: Path) -> None:
    line = _line_bytes(tmp_path)
    log = TickLog(tmp_path / "ticks.jsonl", segment_bytes=10 * line)
    _write(log, range(100, 135))
    log.close()
    files = tick_log_files(tmp_path / "ticks.jsonl")
    assert [p.name for p in files] == ["ticks.0001.jsonl", "ticks.0002.jsonl", "ticks.0003.jsonl", "ticks.jsonl"]
    assert _ticks(files) == list(range(100, 135))
    for p in files[:-1]:  # closed at the first tick that reached the size: about 10 lines each
        assert 10 * line * 0.9 <= p.stat().st_size < 11 * line * 1.1, (p.name, p.stat().st_size)
    assert log.segments_deleted == 0 and log.total_bytes() == sum(p.stat().st_size for p in files)


def test_the_budget_deletes_the_oldest_segments_and_keeps_the_last_ticks(tmp_path: Path) -> None:
    line = _line_bytes(tmp_path)
    segment, budget = 10 * line, 35 * line
    log = TickLog(tmp_path / "ticks.jsonl", segment_bytes=segment, budget_bytes=budget)
    for start in range(100, 300, 20):
        _write(log, range(start, start + 20))
        files = tick_log_files(log.path)
        on_disk = sum(p.stat().st_size for p in files)
        assert on_disk == log.total_bytes() <= budget + segment * 1.1, (on_disk, [p.name for p in files])
    log.close()
    files = tick_log_files(log.path)
    kept = _ticks(files)
    assert kept == list(range(kept[0], 300)) and kept[0] > 100  # a contiguous tail, ending at the last tick
    assert log.segments_deleted > 0 and files[-1] == log.path
    assert files[0].name != "ticks.0001.jsonl"  # the oldest went first


def test_a_second_run_numbers_on_and_counts_the_old_segments(tmp_path: Path) -> None:
    line = _line_bytes(tmp_path)
    first = TickLog(tmp_path / "ticks.jsonl", segment_bytes=10 * line)
    _write(first, range(0, 25))
    first.close()
    os.utime(tmp_path / "ticks.0001.jsonl", (1, 1))
    second = TickLog(tmp_path / "ticks.jsonl", segment_bytes=10 * line, budget_bytes=25 * line)
    _write(second, range(25, 40))
    second.close()
    names = [p.name for p in tick_log_files(second.path)]
    assert "ticks.0001.jsonl" not in names and names[-1] == "ticks.jsonl" and "ticks.0003.jsonl" in names, names
    assert second.segments_deleted >= 1
    assert _ticks(tick_log_files(second.path))[-1] == 39


def test_only_the_tick_logs_own_segments_are_counted(tmp_path: Path) -> None:
    (tmp_path / "operator.0001.jsonl").write_text("{}\n")
    (tmp_path / "ticks.0001.jsonl.bak").write_text("{}\n")
    (tmp_path / "ticks.0002.jsonl").write_text('{"tick": 7}\n')
    assert [p.name for p in tick_log_files(tmp_path / "ticks.jsonl")] == ["ticks.0002.jsonl"]
    log = TickLog(tmp_path / "ticks.jsonl", segment_bytes=10_000)
    assert log.total_bytes() == len('{"tick": 7}\n')
    log.close()


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"segment_bytes": 0}, "tick log segment size must be > 0"),
    ({"budget_bytes": 10}, "a tick log budget needs a segment size"),
])
def test_bad_sizes_are_refused(tmp_path: Path, kwargs: dict[str, int], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        TickLog(tmp_path / "ticks.jsonl", **kwargs)
    assert not (tmp_path / "ticks.jsonl").exists()


@pytest.mark.parametrize(("argv", "match"), [
    (["--ticklog-budget-mb", "100"], "--ticklog-budget-mb needs --ticklog-segment-mb"),
    (["--ticklog-segment-mb", "-1"], "--ticklog-segment-mb: expected a number of MB > 0, got -1.0"),
    (["--ticklog-segment-mb", "8", "--ticklog-budget-mb", "inf"], "--ticklog-budget-mb: expected a number of MB > 0, got inf"),
])
def test_bad_flags_name_the_flag(argv: list[str], match: str) -> None:
    import argparse
    parser = argparse.ArgumentParser()
    add_ticklog_arguments(parser)
    with pytest.raises(ValueError, match=match):
        ticklog_options(parser.parse_args(argv))
    assert ticklog_options(parser.parse_args(["--ticklog-segment-mb", "8", "--ticklog-budget-mb", "64"])) == (8.0, 64.0)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"log_segment_mb": float("nan")}, "LoopConfig.log_segment_mb must be a finite number of MB > 0, got nan"),
    ({"log_segment_mb": 1.0, "log_budget_mb": 0.0}, "LoopConfig.log_budget_mb must be a finite number of MB > 0"),
    ({"log_budget_mb": 10.0}, "LoopConfig.log_budget_mb needs log_segment_mb"),
])
def test_the_loop_config_refuses_bad_sizes(kwargs: dict[str, float], match: str) -> None:
    from gcs.loop.runner import LoopConfig

    with pytest.raises(ValueError, match=match):
        LoopConfig(**kwargs)
    assert LoopConfig(log_segment_mb=8.0, log_budget_mb=64.0).log_budget_mb == 64.0


def test_a_segment_that_cannot_be_closed_leaves_the_log_whole(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                               caplog: pytest.LogCaptureFixture) -> None:
    line = _line_bytes(tmp_path)
    log = TickLog(tmp_path / "ticks.jsonl", segment_bytes=10 * line)

    def refuse(self: Path, target: Path) -> Path:
        raise PermissionError("read-only directory")

    monkeypatch.setattr(Path, "rename", refuse)
    _write(log, range(0, 30))
    log.close()
    assert [p.name for p in tick_log_files(log.path)] == ["ticks.jsonl"] and _ticks([log.path]) == list(range(30))
    errors = [r for r in caplog.records if r.levelname == "ERROR"]
    assert len(errors) == 1 and "no more segments" in errors[0].getMessage()
