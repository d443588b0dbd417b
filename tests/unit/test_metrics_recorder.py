"""The backend-neutral recorder: canyon bookkeeping, phases and attitude statistics."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.types import Environment, Wall
from gcs.loop.metrics import TIMESERIES_COLUMNS, MetricsRecorder

HEAD = np.tile([1.0, 0.0, 0.0], (4, 1))
ACTIVE = np.ones(4, bool)


def line(north: float) -> np.ndarray:
    return np.array([[north, 3.0 * k, -10.0] for k in range(4)])


def test_attitude_from_vehicles_and_phases() -> None:
    rec = MetricsRecorder(4, Environment(), link_radius_m=20.0)
    for k in range(10):
        influenced = 3 <= k < 6
        roll = 0.1 if influenced else 0.0
        att = np.tile([roll, 0.05, np.radians(90.0)], (4, 1))
        rec.record(k * 0.1, line(k * 0.3), HEAD, ACTIVE, np.array([1.0, 0, 0]) if influenced else np.zeros(3),
                   alpha=5.0, engaged=(influenced, False), attitude_rpy_rad=att)
    s = rec.summary(steps=9, duration_s=0.9)
    assert s["yaw_mean_deg"] == pytest.approx(90.0)
    assert s["pitch_mean_deg"] == pytest.approx(np.degrees(0.05))
    assert s["roll_mean_deg_influenced"] == pytest.approx(np.degrees(0.1))
    assert s["roll_mean_deg_autonomous"] == pytest.approx(0.0)
    assert s["influence_active_fraction"] == pytest.approx(0.3)
    assert s["p_group_before"] == pytest.approx(1.0)


def test_kinematic_yaw_comes_from_headings_and_roll_is_unknown() -> None:
    rec = MetricsRecorder(4, Environment(), link_radius_m=20.0)
    east = np.tile([0.0, 1.0, 0.0], (4, 1))
    rec.record(0.0, line(0.0), east, ACTIVE, np.zeros(3), 0.0)
    row = rec.timeseries()[0]
    assert row[TIMESERIES_COLUMNS.index("yaw_mean_deg")] == pytest.approx(90.0)
    assert np.isnan(row[TIMESERIES_COLUMNS.index("roll_mean_deg")])
    assert "roll_mean_deg" not in rec.summary(steps=0, duration_s=0.0)


def test_canyon_pass_needs_the_gap_not_the_wall() -> None:
    wall = Wall(north_m=5.0, thickness_m=2.0, gap_east_min_m=2.0, gap_east_max_m=7.0)
    rec = MetricsRecorder(4, Environment(walls=(wall,)), link_radius_m=20.0)
    # agents at east 0, 3, 6, 9: agents 1 and 2 are in the gap; 0 and 3 cross through solid wall
    for k, north in enumerate((0.0, 5.0, 10.0)):
        rec.record(float(k), line(north), HEAD, ACTIVE, np.zeros(3), 0.0)
    s = rec.summary(steps=2, duration_s=2.0)
    assert s["agents_passed"] == [False, True, True, False]
    assert s["agents_breached_wall"] == 2
    assert s["traversed"] is False  # only half got through honestly
    assert s["safety_events"] == 2  # the two agents inside the wall at t=1
