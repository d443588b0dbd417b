"""Calibration maths (tracking -> world NED) and the pose/anchor filters."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vr_input.calibration import (
    AXES_TRACKING_TO_NED,
    Calibration,
    CentroidAnchor,
    PoseFilter,
    forward_yaw_deg_of,
    rot_tracking_y,
)

angles = st.floats(-720.0, 720.0, allow_nan=False)
scales = st.floats(0.01, 100.0, allow_nan=False)
coords = st.floats(-50.0, 50.0, allow_nan=False)
vec3 = st.tuples(coords, coords, coords).map(np.array)
nonzero_vec3 = vec3.filter(lambda v: np.linalg.norm(v) > 1e-3)


def calibration(scale: float, yaw: float, fwd: float, ref: np.ndarray) -> Calibration:
    return Calibration(scale=scale, yaw_deg=yaw, forward_yaw_deg=fwd, reference_tracking=ref)


@settings(max_examples=60, deadline=None)
@given(scales, angles, angles, vec3)
def test_rotation_is_proper_orthonormal(scale, yaw, fwd, ref):
    r = calibration(scale, yaw, fwd, ref).rotation
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=60, deadline=None)
@given(scales, angles, angles, vec3, nonzero_vec3)
def test_normals_are_unit_and_not_scaled(scale, yaw, fwd, ref, n):
    c = calibration(scale, yaw, fwd, ref)
    out = c.direction_to_world(n)
    assert np.linalg.norm(out) == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(c.direction_to_tracking(out), n / np.linalg.norm(n), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(scales, angles, angles, vec3, vec3, vec3, vec3)
def test_position_and_velocity_round_trip(scale, yaw, fwd, ref, p, v, anchor):
    c = calibration(scale, yaw, fwd, ref)
    world = c.position_to_world(p, anchor)
    assert np.allclose(c.position_to_tracking(world, anchor), p, atol=1e-9 * (1 + scale))
    vw = c.velocity_to_world(v, anchor)
    assert np.allclose(c.velocity_to_tracking(vw, anchor), v, atol=1e-9 * (1 + scale))
    # velocities scale with the scale, distances from the anchor too
    assert np.linalg.norm(c.velocity_to_world(v)) == pytest.approx(scale * np.linalg.norm(v), rel=1e-9, abs=1e-9)
    assert np.linalg.norm(world - anchor) == pytest.approx(scale * np.linalg.norm(p - ref), rel=1e-9, abs=1e-9)


def test_axis_convention_forward_north_right_east_up_minus_down():
    c = Calibration(scale=10.0)
    anchor = np.array([100.0, 50.0, -20.0])
    assert np.allclose(c.position_to_world([0, 0, -1], anchor), anchor + [10, 0, 0])  # forward (-Z) -> north
    assert np.allclose(c.position_to_world([1, 0, 0], anchor), anchor + [0, 10, 0])  # right (+X) -> east
    assert np.allclose(c.position_to_world([0, 1, 0], anchor), anchor + [0, 0, -10])  # up (+Y) -> -down
    assert np.linalg.det(AXES_TRACKING_TO_NED) == pytest.approx(1.0)


def test_yaw_turns_forward_toward_east():
    c = Calibration(scale=1.0, yaw_deg=90.0)
    assert np.allclose(c.direction_to_world([0, 0, -1]), [0, 1, 0], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.floats(-179.0, 179.0))
def test_forward_yaw_calibration_undoes_the_operator_turn(theta):
    device = rot_tracking_y(theta)  # the operator (headset) turned by theta
    assert forward_yaw_deg_of(device) == pytest.approx(theta, abs=1e-9)
    c = Calibration(forward_yaw_deg=forward_yaw_deg_of(device))
    # whatever way they face, their forward maps to north
    assert np.allclose(c.direction_to_world(device @ [0, 0, -1]), [1, 0, 0], atol=1e-9)


def test_bad_calibration_values_rejected():
    with pytest.raises(ValueError, match="scale"):
        Calibration(scale=0.0)
    with pytest.raises(ValueError, match="reference_tracking"):
        Calibration(reference_tracking=[0.0, math.nan, 0.0])


def test_pose_filter_rejects_nonfinite_bad_rotation_and_jumps_and_counts_them():
    f = PoseFilter(max_speed_m_s=5.0, jump_margin_m=0.01, max_rejects=3)
    eye = np.eye(3)
    assert f.accept(0.0, [0, 0, 0], eye)
    assert not f.accept(0.01, [math.nan, 0, 0], eye)
    assert not f.accept(0.01, [0, 0, 0], eye * 2.0)
    assert not f.accept(0.02, [1.0, 0, 0], eye)  # 1 m in 20 ms: a jump
    assert (f.rejected_nonfinite, f.rejected_rotation, f.rejected_jump) == (1, 1, 1)
    assert f.rejected == 3
    assert np.array_equal(f.pos, [0, 0, 0])  # the last good pose is kept
    assert f.accept(0.03, [0.05, 0, 0], eye)  # a plausible move is taken
    # the device really moved: after max_rejects consecutive jumps the new place is accepted
    assert not f.accept(0.04, [3.0, 0, 0], eye)
    assert not f.accept(0.05, [3.0, 0, 0], eye)
    assert f.accept(0.06, [3.0, 0, 0], eye)
    assert np.array_equal(f.pos, [3.0, 0, 0]) and np.array_equal(f.vel, [0, 0, 0])


def test_pose_filter_uses_device_velocity_or_filtered_differences():
    f = PoseFilter(vel_smoothing_s=0.05)
    f.accept(0.0, [0, 0, 0], np.eye(3), np.array([1.0, 2.0, 3.0]))
    assert np.array_equal(f.vel, [1, 2, 3])
    g = PoseFilter(vel_smoothing_s=0.05)
    for k in range(200):  # 1 m/s along x, sampled at 100 Hz, no device velocity
        g.accept(k * 0.01, [k * 0.01, 0, 0], np.eye(3), None)
    assert g.vel == pytest.approx([1.0, 0.0, 0.0], abs=1e-6)


def test_centroid_anchor_smooths_and_reports_its_velocity():
    a = CentroidAnchor("centroid", smoothing_s=0.5)
    pos, vel = a.update(0.0, np.array([0.0, 0.0, 0.0]))
    assert np.array_equal(pos, [0, 0, 0]) and np.array_equal(vel, [0, 0, 0])
    pos, vel = a.update(0.5, np.array([10.0, 0.0, 0.0]))  # one time constant: 1 - 1/e of the step
    assert pos[0] == pytest.approx(10.0 * (1 - math.exp(-1)))
    assert vel[0] == pytest.approx(pos[0] / 0.5)
    for k in range(2, 200):  # a centroid moving at 3 m/s: the anchor follows at the same speed
        pos, vel = a.update(k * 0.1, np.array([3.0 * k * 0.1, 0.0, 0.0]))
    assert vel[0] == pytest.approx(3.0, rel=1e-6)
    fixed = CentroidAnchor("fixed", np.array([1.0, 2.0, 3.0]))
    assert np.array_equal(fixed.update(1.0, np.array([9.0, 9.0, 9.0]))[0], [1, 2, 3])
    with pytest.raises(ValueError, match="anchor must be 'fixed' or 'centroid', got 'wherever'"):
        CentroidAnchor("wherever")
