"""The fault recorder's separation figures: the GCS's raw view, the view carried by each
position's age (as the safety layer carries it) and the true separation from tapped reports."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gcs.chaos.recorder import Recorder
from gcs.chaos.wire import PositionTapFactory
from gcs.types import Environment
from tests.console.console_fakes import make_fleet, make_snapshot

ENV = Environment(ground=True, ceiling_d_m=-80.0, min_separation_m=0.5)


def _two_closing(age_s: float):
    """Vehicle 2 flies north at 3 m/s behind vehicle 1 (hovering 1.0 m ahead of where vehicle 2
    stood ``age_s`` ago): its old position reads 1.0 m apart, carried by its age 1.0 - 3*age."""
    fleet = make_fleet(2, t_s=50.0)
    pos = np.array([[10.0, 0.0, -20.0], [9.0, 0.0, -20.0]])
    vel = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    return dataclasses.replace(fleet, pos_ned=pos, pos_local_ned=pos.copy(), vel_ned=vel,
                               pos_t_s=np.array([50.0, 50.0 - age_s]))


@pytest.mark.parametrize("age_s", [0.0, 0.1, 0.2])
def test_the_carried_view_moves_an_old_position_by_its_age(age_s: float) -> None:
    rec = Recorder(ENV)
    fleet = _two_closing(age_s)
    rec(make_snapshot(fleet), None)
    assert rec.min_sep == pytest.approx(1.0)
    assert rec.view_dr_min_sep == pytest.approx(1.0 - 3.0 * age_s)


def test_the_carried_view_stops_at_the_safety_layers_report_age() -> None:
    """A position 5 s old is carried 1 s at most (SafetyConfig.max_report_age_s): 1 m + 3 m past
    the hovering one, 2 m apart, not 14 m."""
    rec = Recorder(ENV)
    rec(make_snapshot(_two_closing(5.0)), None)
    assert rec.view_dr_min_sep == pytest.approx(2.0)


def _three_with_a_lost_one_first():
    """Vehicle 1, unheard (link lost), sits 0.1 m from vehicle 2; vehicles 2 and 3 are 2 m apart,
    vehicle 3's position 0.5 s old while it closes on 2 at 2 m/s (carried: 1 m apart)."""
    fleet = make_fleet(3, t_s=50.0, lost=(1,))
    pos = np.array([[0.1, 0.0, -20.0], [0.0, 0.0, -20.0], [-2.0, 0.0, -20.0]])
    vel = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [2.0, 0.0, 0.0]])
    return dataclasses.replace(fleet, pos_ned=pos, pos_local_ned=pos.copy(), vel_ned=vel,
                               pos_t_s=np.array([50.0, 50.0, 49.5]))


@pytest.mark.parametrize("ignore", [set(), {1}])
def test_an_unheard_or_ignored_vehicle_counts_in_no_figure(ignore: set[int]) -> None:
    rec = Recorder(ENV, ignore=ignore)
    rec(make_snapshot(_three_with_a_lost_one_first()), None)
    assert rec.min_sep == pytest.approx(2.0)
    assert rec.view_dr_min_sep == pytest.approx(1.0)


def test_a_recorder_without_prediction_carries_nothing() -> None:
    rec = Recorder(ENV, max_report_age_s=0.0)  # a rig with prediction off: the safety layer's own setting
    rec(make_snapshot(_three_with_a_lost_one_first()), None)
    assert rec.view_dr_min_sep == pytest.approx(2.0)


def test_the_true_separation_comes_from_the_tapped_reports() -> None:
    """The tap saw vehicle 3's newer report the wire then dropped: 0.8 m from vehicle 2, 0.2 s
    ago, standing still; the GCS's view still has it 2 m away."""
    tap = PositionTapFactory()
    tap.latest = {2: (50.0, (0.0, 0.0, -20.0), (0.0, 0.0, 0.0)), 3: (49.8, (-0.8, 0.0, -20.0), (0.0, 0.0, 0.0))}
    rec = Recorder(ENV, tap=tap)
    rec(make_snapshot(_three_with_a_lost_one_first()), None)
    assert rec.true_min_sep == pytest.approx(0.8) and rec.true_breaches == 0
    assert rec.min_sep == pytest.approx(2.0)
