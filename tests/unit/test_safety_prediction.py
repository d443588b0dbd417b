"""gcs.safety under loss (F8): reports dead-reckoned by their age, separation widened by the
measured loss. Pure arrays; hypothesis where the claim is a property."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.safety import SafetyConfig, apply_safety, dead_reckon, loss_margin, separation_filter
from gcs.types import Environment

ENV = Environment(geofence_min_ned=[-30, -30, -40], geofence_max_ned=[30, 30, -1], min_separation_m=0.5)
CFG = SafetyConfig()
positions = arrays(float, (8, 3), elements=st.floats(-6, 6))
velocities = arrays(float, (8, 3), elements=st.floats(-4, 4))
ages = arrays(float, (8,), elements=st.floats(0.0, CFG.max_report_age_s))


def _same(a, b) -> None:
    assert np.array_equal(a.vel_ned, b.vel_ned)
    assert np.array_equal(a.separation_limited, b.separation_limited)
    assert np.array_equal(a.fence_limited, b.fence_limited)
    assert a.min_pair_distance_m == b.min_pair_distance_m


@settings(max_examples=80, deadline=None)
@given(positions, velocities, velocities)
def test_fresh_reports_and_no_loss_give_todays_filter(pos, cmd, meas) -> None:
    before = apply_safety(pos, cmd, ENV, CFG, vel_meas_ned=meas)
    after = apply_safety(pos, cmd, ENV, CFG, vel_meas_ned=meas, report_age_s=np.zeros(8), loss=np.zeros(8))
    _same(before, after)
    out0, lim0, d0 = separation_filter(pos, cmd, 0.75)
    out1, lim1, d1 = separation_filter(pos, cmd, 0.75, margin_m=np.zeros(8))
    assert np.array_equal(out0, out1) and np.array_equal(lim0, lim1) and d0 == d1


@settings(max_examples=80, deadline=None)
@given(positions, velocities, velocities, ages)
def test_stale_reports_of_constant_velocity_motion_give_the_exact_positions_filter(pos, cmd, vel, age) -> None:
    """Vehicles at constant velocity, each report ``age`` old: dead reckoning recovers where
    they are, so the filter decides as it would on the exact positions."""
    stale = pos - vel * age[:, None]
    exact = apply_safety(pos, cmd, ENV, CFG, vel_meas_ned=vel, report_age_s=np.zeros(8))
    predicted = apply_safety(stale, cmd, ENV, CFG, vel_meas_ned=vel, report_age_s=age)
    assert np.allclose(predicted.vel_ned, exact.vel_ned, atol=1e-6)
    assert abs(predicted.min_pair_distance_m - exact.min_pair_distance_m) < 1e-6


def _breach(pos_true: np.ndarray, vel_true: np.ndarray, v_sp: np.ndarray, target_m: float, cfg: SafetyConfig) -> float:
    """How much faster the pair closes, on the true geometry (at the lag ahead), than the law
    allows (0 beyond the guard distance, where the law promises nothing)."""
    p = pos_true + vel_true * cfg.lag_s
    diff = p[1] - p[0]
    d = float(np.linalg.norm(diff))
    if d >= cfg.separation_guard_m:
        return 0.0
    e = diff / max(d, 1e-9)
    closing = float((v_sp[0] - v_sp[1]) @ e)
    return max(0.0, closing - (d - target_m) / cfg.separation_horizon_s)


@settings(max_examples=150, deadline=None)
@given(arrays(float, (2, 3), elements=st.floats(-2, 2)), arrays(float, (2, 3), elements=st.floats(-4, 4)),
       arrays(float, (2, 3), elements=st.floats(-4, 4)), arrays(float, (2,), elements=st.floats(0.0, 1.0)))
def test_prediction_never_increases_a_breach_for_constant_velocity_motion(pos, vel, cmd, age) -> None:
    """A pair in constant-velocity motion reported ``age`` late: the setpoints of the predicting
    filter never close the pair faster (on the true geometry) than the law allows, and so never
    more than those of the filter judging the stale reports. (No fence and no speed clip here:
    those act after separation and may take some of its correction back, with or without
    prediction.)"""
    env = Environment(min_separation_m=0.5)
    cfg = SafetyConfig(max_speed_h_m_s=100.0, max_speed_v_m_s=100.0)
    target = env.min_separation_m + cfg.separation_buffer_m
    stale = pos - vel * age[:, None]
    if np.linalg.norm((pos[1] - pos[0]) + (vel[1] - vel[0]) * cfg.lag_s) < 1e-3:
        return  # coincident at the lag: no line between them to judge along
    old = apply_safety(stale, cmd, env, cfg, vel_meas_ned=vel)
    new = apply_safety(stale, cmd, env, cfg, vel_meas_ned=vel, report_age_s=age)
    b_old = _breach(pos, vel, old.vel_ned, target, cfg)
    b_new = _breach(pos, vel, new.vel_ned, target, cfg)
    assert b_new <= 1e-9
    assert b_new <= b_old + 1e-9


@settings(max_examples=80, deadline=None)
@given(arrays(float, (2, 3), elements=st.floats(-3, 3)), arrays(float, (2, 3), elements=st.floats(-4, 4)),
       st.floats(0.0, 0.6))
def test_loss_only_slows_a_pair_down(pos, cmd, q) -> None:
    """A pair's closing speed with a loss margin is never above the one without."""
    vel = cmd.copy()
    e_dir = pos[1] - pos[0]
    if np.linalg.norm(e_dir) < 1e-3:
        return
    e = e_dir / np.linalg.norm(e_dir)
    clean = apply_safety(pos, cmd, Environment(min_separation_m=0.5), CFG, vel_meas_ned=vel, loss=np.zeros(2))
    lossy = apply_safety(pos, cmd, Environment(min_separation_m=0.5), CFG, vel_meas_ned=vel, loss=np.full(2, q))
    p_sep = pos + vel * CFG.lag_s
    e_sep = p_sep[1] - p_sep[0]
    if np.linalg.norm(e_sep) < 1e-3:
        return
    e = e_sep / np.linalg.norm(e_sep)
    assert (lossy.vel_ned[0] - lossy.vel_ned[1]) @ e <= (clean.vel_ned[0] - clean.vel_ned[1]) @ e + 1e-9


def test_loss_margin_and_dead_reckoning_figures() -> None:
    vel = np.array([[3.0, 0.0, 0.0], [0.0, 0.0, 0.0], [3.0, 4.0, 0.0]])
    m = loss_margin(vel, np.array([0.3, 0.3, 0.0]), CFG)
    assert m[0] == pytest.approx(3.0 * CFG.loss_time_s * 0.3 / 0.7) and m[1] == 0.0 and m[2] == 0.0
    assert loss_margin(vel, np.array([0.99, np.nan, 0.5]), CFG)[0] == pytest.approx(
        3.0 * CFG.loss_time_s * CFG.max_loss / (1 - CFG.max_loss))  # clipped, NaN read as no loss
    p = dead_reckon(np.zeros((3, 3)), vel, np.array([0.2, 5.0, np.inf]), max_age_s=1.0)
    assert np.allclose(p, [[0.6, 0, 0], [0, 0, 0], [3.0, 4.0, 0]])  # ages clamped to 1 s


def test_a_head_on_pair_reported_late_stops_where_the_exact_one_does() -> None:
    """The F8 case in numbers: 3 m/s each, head on, 1.6 m apart; reports 0.3 s old read as 3.4 m.
    Judged on the stale reports, the filter lets them close at full speed; predicted, it stops them."""
    pos = np.array([[0.0, 0.0, -8.0], [1.6, 0.0, -8.0]])
    vel = np.array([[3.0, 0.0, 0.0], [-3.0, 0.0, 0.0]])
    stale = pos - vel * 0.3
    env = Environment(min_separation_m=0.5)
    cfg = SafetyConfig(lag_s=0.0)
    old = apply_safety(stale, vel, env, cfg, vel_meas_ned=vel)
    new = apply_safety(stale, vel, env, cfg, vel_meas_ned=vel, report_age_s=np.full(2, 0.3))
    closing_old = old.vel_ned[0, 0] - old.vel_ned[1, 0]
    closing_new = new.vel_ned[0, 0] - new.vel_ned[1, 0]
    assert closing_new <= (1.6 - 0.75) / cfg.separation_horizon_s + 1e-9 < closing_old
