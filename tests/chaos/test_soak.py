"""The short soak (gcs/chaos/soak.py; the 8-hour one is ``swarmgcs soak``, figures in
docs/reliability.md): two minutes of simulated time in lockstep through the console's port, one
row each 40 simulated seconds, the last vehicle killed and restarted in each."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from apps.soak import verdict
from gcs.chaos.logcheck import check_tlog
from gcs.chaos.soak import COLUMNS, SoakConfig, run_soak, table
from gcs.loop.ticklog import tick_log_files

pytestmark = pytest.mark.slow


async def test_a_short_soak_loses_nothing_and_stays_flat(tmp_path: Path, port_offset: int) -> None:
    # tlogs in 0.1 MB segments under a 5 MB budget: 16 vehicles write ~3 MB a 40-s row (0.19 MB
    # each), so the first row stays under the budget and the budget deletes old segments from the
    # second row's end on (in runs here: 0 by the first row's end, 4 by the second's, 22-30 by the
    # third's: an all-day run's disk, bounded). With 0.25 MB segments a vehicle closed one about
    # every 50 s, all 16 together: a row could delete none
    segment_mb, budget_mb = 0.1, 5.0
    # the tick log (~1 MB a row) in 0.2 MB segments under 1 MB
    tick_segment_mb, tick_budget_mb = 0.2, 1.0
    # three rows of 40 simulated seconds (not a minute each: the suite's second-slowest test at
    # 53 s of 2 shared cores; what each row checks needs a kill, a rejoin and a budget crossed)
    cfg = SoakConfig(sim_hours=3 * 40 / 3600, hour_s=40.0, n=16, speed_factor=20.0, pulse_period_s=20.0,
                     offset=port_offset, tlog_segment_mb=segment_mb, tlog_budget_mb=budget_mb,
                     ticklog_segment_mb=tick_segment_mb, ticklog_budget_mb=tick_budget_mb)
    report = await run_soak(cfg, tmp_path)
    why = json.dumps(report, indent=1)
    assert not report["error"], why
    rows = report["hours"]
    assert [r["hour"] for r in rows] == [1, 2, 3], why
    on_disk = json.loads((tmp_path / "soak.json").read_text())
    assert on_disk["hours"] == rows and set(COLUMNS) <= set(rows[0]), why
    for r in rows:
        # every tick of the row's 40 simulated seconds, on its period (lockstep), none late, none lost
        assert r["sim_s"] >= 40.0 and r["tick_hz"] == pytest.approx(report["loop_rate_hz"], abs=0.02), why
        assert r["late_ticks"] == 0 and r["lost_ticks"] == 0, why
        # the killed vehicle was lost, came back and is in the swarm again: nobody unaccounted
        assert r["killed"] and r["rejoined"] and r["lost_events"] >= 1 and r["unaccounted"] == 0, why
        assert r["open_fds"] > 0 and r["rss_mb"] > 0 and r["tlog_mb"] > 0 and r["latency_ms_p99"] > 0, why
        assert r["ticks_mb"] > 0, why
    # the tlogs grow with the flight until the budget holds them: the closed segments within it,
    # plus at most one open segment per vehicle; every file left is a whole tlog
    assert 0 < rows[0]["tlog_mb"] < rows[1]["tlog_mb"], why
    assert rows[2]["tlog_segments_deleted"] > rows[1]["tlog_segments_deleted"] >= 0, why
    assert rows[2]["tlog_mb"] <= budget_mb + 16 * segment_mb + 0.01, why
    tlogs = sorted((tmp_path / "tlogs").glob("*.tlog"))
    assert any(p.name.count(".") == 2 for p in tlogs), [p.name for p in tlogs]  # numbered segments kept
    assert all(check_tlog(p).intact for p in tlogs), [p.name for p in tlogs if not check_tlog(p).intact]
    # the tick log likewise: old segments deleted, what is left is the flight's last ticks, in order
    assert rows[2]["ticklog_segments_deleted"] > rows[0]["ticklog_segments_deleted"] >= 0, why
    assert rows[2]["ticks_mb"] <= tick_budget_mb + tick_segment_mb + 0.01, why
    files = tick_log_files(tmp_path / "ticks.jsonl")
    assert len(files) >= 2 and files[-1].name == "ticks.jsonl", files
    ticks = [json.loads(line)["tick"] for p in files for line in p.read_text().splitlines()]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks))) and ticks[0] > 0, (ticks[:3], ticks[-3:])
    # descriptors do not grow with the kills
    assert rows[2]["open_fds"] <= rows[1]["open_fds"] + 2, why
    assert report["pulse_cycles"] >= 6 and report["land_accepted"] == 16, why
    assert verdict(report) == [], why
    lines = table(rows).splitlines()
    assert lines[0] == "| " + " | ".join(COLUMNS) + " |" and len(lines) == 2 + len(rows)


def test_the_verdict_names_what_missed() -> None:
    base = {"hour": 1, "rss_mb": 100.0, "open_fds": 40, "lost_ticks": 0, "unaccounted": 0}
    rows = [dict(base), dict(base, hour=2, rss_mb=110.0), dict(base, hour=3, rss_mb=116.0, open_fds=41),
            dict(base, hour=4, rss_mb=117.0, lost_ticks=2, unaccounted=1)]
    assert verdict({"hours": rows, "error": ""}) == [
        "hour 3: rss_mb grew 110.0 -> 116.0 (more than 5 %)",
        "hour 4: 2 lost ticks, 1 vehicles unaccounted",
    ]
    assert verdict({"hours": [], "error": "RuntimeError: x"}) == ["error: RuntimeError: x", "no row was measured"]


@pytest.mark.parametrize("args, needle", [
    (["--sim-hours", "0"], "--sim-hours must be > 0"),
    (["--count", "1"], "--count 2..48"),
    (["--hour-s", "5"], "--hour-s >= 10"),
    (["--tlog-budget-mb", "5"], "--tlog-budget-mb needs --tlog-segment-mb"),
    (["--ticklog-segment-mb", "0"], "--ticklog-segment-mb: expected a number of MB > 0, got 0.0"),
])
def test_bad_arguments_exit_2_in_one_line(tmp_path: Path, args: list[str], needle: str) -> None:
    r = subprocess.run([sys.executable, "-m", "apps.cli", "soak", "--out", str(tmp_path / "soak"), *args],
                       capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and needle in r.stderr, r.stderr
    assert not r.stdout and not (tmp_path / "soak").exists()  # nothing flew, nothing written
