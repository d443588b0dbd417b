"""The influence law: hand-computed cases and properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.influence import hand_influence, influence_field
from gcs.types import ControllerPair, ControllerPose, InfluenceSign, Tuning, idle_pose

finite = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
vec3 = arrays(float, 3, elements=finite)


def pose(pos, normal, vel=(0, 0, 0), engaged=True, valid=True, weight=1.0):
    return ControllerPose(np.array(pos, float), np.array(normal, float), np.array(vel, float), valid, engaged, 0.0, weight)


def test_hand_computed_stiffness_and_damping() -> None:
    # plane through the origin facing north; agent 3 m north moving north at 2 m/s
    tuning = Tuning(alpha=5, K=np.eye(3), B=0.5 * np.eye(3))
    u = hand_influence(np.array([[3.0, 7.0, -2.0]]), np.array([[2.0, 1.0, 0.0]]), pose([0, 0, 0], [1, 0, 0]), tuning)
    # -(0.5*2 + 1*3) along north
    np.testing.assert_allclose(u, [[-4.0, 0.0, 0.0]])


def test_controller_velocity_is_relative() -> None:
    tuning = Tuning(alpha=1, K=np.zeros(3), B=np.eye(3))
    # hand moves north at 2 m/s, agent still: agent lags the plane, pushed north (+2)
    u = hand_influence(np.zeros((1, 3)), np.zeros((1, 3)), pose([0, 0, 0], [1, 0, 0], vel=[2, 0, 0]), tuning)
    np.testing.assert_allclose(u, [[2.0, 0.0, 0.0]])


def test_literal_sign_is_the_opposite() -> None:
    pos = np.array([[3.0, 1.0, 2.0]])
    hand = pose([0, 0, 0], [0.0, 0.6, 0.8])
    restoring = hand_influence(pos, np.zeros((1, 3)), hand, Tuning(1))
    literal = hand_influence(pos, np.zeros((1, 3)), hand, Tuning(1, sign=InfluenceSign.LITERAL))
    np.testing.assert_allclose(literal, -restoring)
    assert np.any(restoring != 0)


def test_anisotropic_K_scales_each_axis() -> None:
    hand = pose([0, 0, 0], np.array([1.0, 1.0, 0.0]) / np.sqrt(2))
    u = hand_influence(np.array([[np.sqrt(2), 0.0, 0.0]]), np.zeros((1, 3)), hand, Tuning(1, K=[2, 0, 0], B=0))
    # offset along n = 1; n*1 = (0.707, 0.707, 0); K picks 2*north only
    np.testing.assert_allclose(u, [[-2 / np.sqrt(2), 0.0, 0.0]])


@pytest.mark.parametrize("hand", [idle_pose(), pose([0, 0, 0], [1, 0, 0], engaged=False), pose([0, 0, 0], [1, 0, 0], valid=False)])
def test_inactive_hand_contributes_nothing(hand: ControllerPose) -> None:
    u = hand_influence(np.ones((4, 3)), np.ones((4, 3)), hand, Tuning(5))
    assert np.array_equal(u, np.zeros((4, 3)))


def test_weight_scales_linearly() -> None:
    pos = np.array([[5.0, 0, 0]])
    full = hand_influence(pos, np.zeros((1, 3)), pose([0, 0, 0], [1, 0, 0]), Tuning(1))
    half = hand_influence(pos, np.zeros((1, 3)), pose([0, 0, 0], [1, 0, 0], weight=0.5), Tuning(1))
    np.testing.assert_allclose(half, 0.5 * full)


@settings(max_examples=60, deadline=None)
@given(x=vec3, v=vec3, xc=vec3, vc=vec3, n=vec3.filter(lambda a: np.linalg.norm(a) > 1e-3),
       k=st.floats(0, 10), b=st.floats(0, 10))
def test_isotropic_gains_give_u_along_the_normal(x, v, xc, vc, n, k, b) -> None:
    hand = pose(xc, n, vel=vc)
    u = hand_influence(x[None, :], v[None, :], hand, Tuning(1, K=k, B=b))[0]
    n_hat = hand.normal_ned
    # u is parallel to n: its component perpendicular to n vanishes
    perp = u - (u @ n_hat) * n_hat
    assert np.linalg.norm(perp) <= 1e-9 * (1 + np.linalg.norm(u))
    expected = -(b * ((v - vc) @ n_hat) + k * ((x - xc) @ n_hat))
    assert u @ n_hat == pytest.approx(expected, rel=1e-9, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(x=vec3, xc=vec3, n=vec3.filter(lambda a: np.linalg.norm(a) > 1e-3))
def test_flipping_the_normal_changes_nothing(x, xc, n) -> None:
    # the law depends on n only through n n^T, so a controller held the other way round acts the same
    a = hand_influence(x[None, :], np.zeros((1, 3)), pose(xc, n), Tuning(1, K=[1, 2, 3], B=[0.5, 1, 2]))
    b = hand_influence(x[None, :], np.zeros((1, 3)), pose(xc, -n), Tuning(1, K=[1, 2, 3], B=[0.5, 1, 2]))
    np.testing.assert_allclose(a, b, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(x=vec3, xc=vec3, n=vec3.filter(lambda a: np.linalg.norm(a) > 1e-3))
def test_mirror_symmetry_about_the_plane(x, xc, n) -> None:
    hand = pose(xc, n)
    n_hat = hand.normal_ned
    mirrored = x - 2 * ((x - xc) @ n_hat) * n_hat
    u = hand_influence(x[None, :], np.zeros((1, 3)), hand, Tuning(1))[0]
    u_m = hand_influence(mirrored[None, :], np.zeros((1, 3)), hand, Tuning(1))[0]
    np.testing.assert_allclose(u_m, -u, atol=1e-8)


def test_two_hands_add() -> None:
    pos = np.array([[1.0, 2.0, 3.0], [-4.0, 0.0, 1.0]])
    vel = np.array([[0.5, 0, 0], [0, 1, 0]])
    left, right = pose([0, 0, 0], [1, 0, 0]), pose([0, 1, 0], [0, 1, 0], vel=[0, 2, 0])
    t = Tuning(5)
    total = influence_field(pos, vel, ControllerPair(left, right), t)
    np.testing.assert_allclose(total, hand_influence(pos, vel, left, t) + hand_influence(pos, vel, right, t))


@pytest.mark.parametrize(
    "kwargs, needle",
    [({"alpha": -1}, "alpha"), ({"alpha": float("nan")}, "alpha"), ({"alpha": 1, "K": [1, 2]}, "Tuning.K"),
     ({"alpha": 1, "B": [[1, 0, 0], [0, np.inf, 0], [0, 0, 1]]}, "Tuning.B"), ({"alpha": 1, "sign": "upside"}, "upside")],
)
def test_tuning_validation(kwargs, needle) -> None:
    with pytest.raises(ValueError, match=needle):
        Tuning(**kwargs)


def test_tuning_is_immutable_and_diagonal_by_default() -> None:
    t = Tuning(5, K=[1, 2, 3])
    np.testing.assert_array_equal(t.K, np.diag([1.0, 2.0, 3.0]))
    with pytest.raises(ValueError, match="read-only"):
        t.K[0, 0] = 9.0
    assert t.same_as(Tuning(5, K=np.diag([1, 2, 3])))
    assert not t.same_as(t.with_(alpha=4))


def test_u_max_limits_every_agent_and_keeps_directions():
    from gcs.influence import limit_influence

    rng = np.random.default_rng(4)
    u = rng.normal(0.0, 3.0, (50, 3))
    u[0] = 0.0
    tuning = Tuning(5.0, u_max=0.3)
    limited = limit_influence(u, tuning)
    assert (np.linalg.norm(5.0 * limited, axis=1) <= 0.3 + 1e-12).all()
    big = np.linalg.norm(5.0 * u, axis=1) > 0.3
    assert np.allclose(np.linalg.norm(5.0 * limited[big], axis=1), 0.3)
    cos = np.sum(limited[big] * u[big], axis=1) / np.linalg.norm(limited[big], axis=1) / np.linalg.norm(u[big], axis=1)
    assert np.allclose(cos, 1.0)
    assert (limited[0] == 0.0).all()
    assert limit_influence(u, Tuning(5.0)) is u  # no limit: eq. 7 untouched
    assert Tuning(5.0, u_max=0.3).with_(alpha=1.0).u_max == 0.3
    assert not Tuning(5.0, u_max=0.3).same_as(Tuning(5.0))
    with pytest.raises(ValueError, match="u_max"):
        Tuning(5.0, u_max=-1.0)
