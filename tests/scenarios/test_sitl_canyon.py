"""One short canyon run on the full stack: 16 point-model vehicles over MAVLink, sped up.

The same scenario file and the same metrics as the kinematic backend: the guided swarm goes
through the gap (never through the wall), and the vehicles' own attitude is recorded.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from scenarios.sitl import SitlOptions
from vr_input.replay import load_recording
from scenarios.run import execute

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def test_guided_canyon_over_mavlink(tmp_path: Path, port_offset: int) -> None:
    # the sitl backend flies in lockstep: 5x is a cap (a busy box slows the flight, no tick is late)
    out = tmp_path / "canyon-sitl"
    execute(ROOT / "scenarios" / "canyon.toml", backend="sitl", out_dir=out,
            overrides={"vehicles.model": "point", "run.duration_s": 45.0}, speed_factor=5.0, quiet=True,
            sitl_options=SitlOptions(port_offset=port_offset), twin=False)
    m = json.loads((out / "metrics.json").read_text())
    assert m["backend"] == "sitl" and m["n_agents"] == 16
    assert m["vehicles_lost"] == 0 and m["landed_all"] and m["disarmed_all"], m
    # the sitl backend's default: GCS and vehicles on one clock, so no tick is ever late
    assert m["lockstep"] is True and m["loop_late_ticks_swarm"] == 0, m
    assert m["traversed"] is True, {k: m[k] for k in ("agents_passed_fraction", "centroid_end_ned")}
    assert m["agents_breached_wall"] == 0
    # the vehicles' own ATTITUDE: small roll and pitch for a cruise at 3 m/s
    assert abs(m["roll_mean_deg"]) < 10 and abs(m["pitch_mean_deg"]) < 15
    assert len(list((out / "tlogs").glob("*.tlog"))) == 16
    assert (out / "trajectories3d.png").stat().st_size > 5_000


def test_pulses_keep_the_scenarios_clock_over_mavlink(tmp_path: Path, port_offset: int) -> None:
    """Pulse times count from the swarm's start, as on the kinematic backend (bring-up takes
    tens of seconds of loop time first), and a +east pulse moves the centroid east."""
    import numpy as np

    out = tmp_path / "pulse-sitl"
    recording = tmp_path / "pulse.jsonl"  # --record on the sitl backend: the operator, on the scenario's clock
    execute(ROOT / "scenarios" / "pulse.toml", backend="sitl", out_dir=out,
            overrides={"vehicles.model": "point", "run.duration_s": 30.0, "operator.times_s": [10.0],
                       "operator.amplitudes_m": [8.0], "operator.widths_s": [8.0]},
            speed_factor=5.0, quiet=True, sitl_options=SitlOptions(port_offset=port_offset), plots=False,
            record_path=recording, twin=False)
    header, times, _walls, pairs = load_recording(recording)
    # sampled from the first tick with swarm members (the OFFBOARD switch takes a second or two of
    # the scenario's clock) to the end, every tick
    assert header["source"].startswith("pulse") and 0.0 <= times[0] < 3.0 and 29.5 < times[-1] <= 30.1, times[::50]
    assert np.allclose(np.diff(times), 0.1, atol=1e-6), np.diff(times).max()
    pushed = [t for t, pair in zip(times, pairs, strict=True) if pair.right.active_weight > 0]
    assert pushed and 9.5 <= pushed[0] <= 10.8 and 17.0 <= pushed[-1] <= 18.5, (pushed[0], pushed[-1])
    ts = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)
    on = np.abs(ts["u_e"]) > 1e-6
    assert on.any()
    t_on = ts["t"][on]
    assert 9.5 <= t_on[0] <= 10.8 and 17.0 <= t_on[-1] <= 18.5, (t_on[0], t_on[-1])
    i0, i1 = np.searchsorted(ts["t"], 10.0), np.searchsorted(ts["t"], 18.0)
    # the pulse puts the plane 8 m east of the centroid and holds it there (pulse.toml: no cap, the
    # stroke-bounded law), and the swarm closes on it: 8.3-9.0 m in those 8 s in four runs at load
    # 4-6 (2026-12-25), while the swarm's own drift over the 8 s before was 0.5-1.2 m
    moved_e = ts["centroid_e"][i1] - ts["centroid_e"][i0]
    assert moved_e > 5.0, moved_e
