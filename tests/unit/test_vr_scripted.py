"""Scripted operators: the geometry they promise, and closed loops on gcs.swarm.step."""

from __future__ import annotations

import numpy as np
import pytest

from gcs import swarm
from gcs.influence import influence_field
from gcs.types import CouzinParams, Environment, SwarmState, SwarmView, Tuning, Wall
from vr_input import OperatorConfigError, make_source

PAPER = Tuning(5.0, K=1.0, B=0.5)  # the paper's alpha = 5, K = I, B = 0.5 I


def view(t: float, pos: np.ndarray, vel: np.ndarray | None = None, env: Environment | None = None) -> SwarmView:
    vel = np.zeros_like(pos) if vel is None else vel
    return SwarmView(t, pos, vel, env or Environment())


def blob(n: int = 16, centre=(0.0, 0.0, -20.0), seed: int = 0) -> np.ndarray:
    return np.asarray(centre) + np.random.default_rng(seed).normal(0.0, 2.0, (n, 3))


# -- pulse ------------------------------------------------------------------------------------
PULSES = {"kind": "pulse", "axis": "east", "times_s": [5.0, 15.0], "amplitudes_m": [5.0, -5.0], "widths_s": [3.0],
          "ramp_s": 0.0}


@pytest.mark.parametrize("axis,vec", [("east", [0, 1, 0]), ("north", [1, 0, 0]), ("up", [0, 0, -1])])
def test_pulse_mean_influence_is_amplitude_times_k_along_axis(axis, vec):
    src = make_source({**PULSES, "axis": axis, "follow": 1.0}, environment=Environment(), seed=0)
    pos = blob()
    vel = np.random.default_rng(1).normal(0, 3, pos.shape)
    for t, amp in ((6.0, 5.0), (16.0, -5.0)):
        pair = src.sample(t, view(t, pos, vel))
        u = influence_field(pos, vel, pair, PAPER)
        assert u.mean(axis=0) == pytest.approx(amp * np.array(vec, float), abs=1e-9)
    for t in (0.0, 4.99, 8.0, 12.0, 18.0, 30.0):  # outside the pulses: nothing at all
        pair = src.sample(t, view(t, pos, vel))
        assert pair.left.active_weight == 0.0 and pair.right.active_weight == 0.0
        assert not influence_field(pos, vel, pair, PAPER).any()


def test_pulse_held_plane_relaxes_as_the_swarm_arrives():
    """follow = 0 (the default): the plane stays where the pulse put it, so the mean pull is
    K (amplitude - distance travelled) - B (mean velocity along the axis) and fades to zero."""
    src = make_source(PULSES, environment=Environment(), seed=0)
    pos = blob()
    vel = np.tile([0.0, 1.0, 0.0], (len(pos), 1))
    u0 = influence_field(pos, vel, src.sample(5.0, view(5.0, pos, vel)), PAPER).mean(axis=0)
    assert u0 == pytest.approx([0.0, 5.0 - 0.5 * 1.0, 0.0], abs=1e-9)
    moved = pos + np.array([0.0, 5.0, 0.0])  # the swarm has reached the plane and stopped
    u1 = influence_field(moved, 0 * vel, src.sample(7.0, view(7.0, moved)), PAPER).mean(axis=0)
    assert u1 == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    with pytest.raises(OperatorConfigError, match="operator.follow"):
        make_source({**PULSES, "follow": 1.5}, environment=Environment(), seed=0)


def test_canyon_nudges_engage_and_release_on_their_cycle():
    wall = Wall(north_m=60.0, thickness_m=4.0, gap_east_min_m=16.0, gap_east_max_m=24.0)
    env = Environment(walls=(wall,))
    src = make_source({"kind": "canyon", "start_s": 10.0, "nudge_on_s": 2.0, "nudge_off_s": 3.0, "latency_s": 0.0},
                      environment=env, seed=0)
    assert [src.nudging(t) for t in (10.0, 11.9, 12.1, 14.9, 15.0, 16.9, 17.5)] == [True, True, False, False, True, True, False]
    held = make_source({"kind": "canyon"}, environment=env, seed=0)
    assert all(held.nudging(t) for t in (0.0, 3.0, 100.0))
    pos = blob()
    engaged = []
    for k in range(int(20.0 / 0.1)):
        t = k * 0.1
        pair = src.sample(t, view(t, pos, env=env))
        engaged.append(pair.right.active_weight > 0)
    engaged = np.array(engaged)
    t = np.arange(len(engaged)) * 0.1
    assert not engaged[t < 10.0].any()
    assert engaged[(t > 10.6) & (t < 12.0)].all()  # held (after the fade-in)
    assert not engaged[(t > 12.6) & (t < 15.0)].any()  # let go (after the fade-out)


def test_pulse_ramps_and_validation():
    src = make_source({**PULSES, "ramp_s": 1.0}, environment=Environment(), seed=0)
    pos = blob()
    weights = [src.sample(t, view(t, pos)).right.weight for t in (5.0, 5.5, 6.0, 6.5, 7.5)]
    assert weights == pytest.approx([0.0, 0.5, 1.0, 1.0, 0.5])
    with pytest.raises(OperatorConfigError, match="overlap"):
        make_source({**PULSES, "times_s": [1.0, 2.0]}, environment=Environment(), seed=0)
    with pytest.raises(OperatorConfigError, match="amplitudes_m"):
        make_source({**PULSES, "amplitudes_m": [1.0, 2.0, 3.0]}, environment=Environment(), seed=0)


def rollout(cfg, tuning: Tuning, seconds: float, *, env: Environment | None = None, params: CouzinParams | None = None,
            spawn_centre=(0.0, 0.0, -20.0), spawn_sd: float = 2.5, seed: int = 3, n: int = 16):
    env = env or Environment()
    params = params or CouzinParams()
    rng = np.random.default_rng(seed)
    pos = np.asarray(spawn_centre) + rng.normal(0, spawn_sd, (n, 3))
    head = np.array([1.0, 0.0, 0.0]) + 0.2 * rng.normal(size=(n, 3))
    state = SwarmState(pos, head, np.ones(n, bool))
    src = make_source(cfg, environment=env, seed=seed) if cfg is not None else None
    centroids = []
    for _ in range(int(round(seconds / params.tau_s))):
        vel = state.vel_ned(params.speed_m_s)
        u = None
        if src is not None:
            pair = src.sample(state.t_s, SwarmView(state.t_s, state.pos_ned, vel, env))
            u = influence_field(state.pos_ned, vel, pair, tuning)
        state = swarm.step(state, params, env, rng, u_ned=u, alpha=tuning.alpha).state
        centroids.append(state.pos_ned.mean(axis=0))
    return np.array(centroids), state


@pytest.mark.parametrize("seed", [1, 2])
def test_pulses_move_the_centroid_along_the_axis_in_the_pulse_direction(seed):
    riding = {**PULSES, "follow": 1.0}  # the plane rides on the centroid: docs/vr_input.md's figures
    c5, _ = rollout(riding, PAPER, 19.0, seed=seed)
    c0, _ = rollout(riding, PAPER.with_(alpha=0.0), 19.0, seed=seed)
    # c[k] is after step k+1, i.e. at t = (k+1) * 0.1 s; pulses 5-8 s (+5 m) and 15-18 s (-5 m)
    def dvel(c, a, b):  # change of the centroid's east velocity across [a, b] s
        v = np.diff(c[:, 1]) / 0.1
        return v[b - 3:b].mean() - v[a - 3:a].mean()
    assert c5[79, 1] - c5[49, 1] > 3.0  # pushed east during the positive pulse
    assert dvel(c5, 50, 80) > 1.0 and dvel(c5, 150, 180) < -1.0  # and turned back by the negative one
    assert dvel(c5, 50, 80) - dvel(c0, 50, 80) > 1.0
    assert dvel(c5, 150, 180) - dvel(c0, 150, 180) < -1.0


def test_alpha_zero_pulses_change_nothing():
    c0, s0 = rollout(PULSES, PAPER.with_(alpha=0.0), 10.0, seed=4)
    cn, sn = rollout(None, PAPER.with_(alpha=0.0), 10.0, seed=4)
    assert np.array_equal(c0, cn) and np.array_equal(s0.pos_ned, sn.pos_ned)


# -- hold -------------------------------------------------------------------------------------
def test_hold_plane_fixed_or_riding_on_the_centroid():
    src = make_source({"kind": "hold", "hands": "both", "pos_ned": [10.0, 0.0, 0.0], "normal_ned": [2.0, 0.0, 0.0],
                       "start_s": 1.0, "stop_s": 5.0}, environment=Environment(), seed=0)
    pos = blob()
    assert src.sample(0.5, view(0.5, pos)).left.active_weight == 0.0
    pair = src.sample(2.0, view(2.0, pos))
    assert np.array_equal(pair.left.pos_ned, [10, 0, 0]) and np.array_equal(pair.right.normal_ned, [1, 0, 0])
    u = influence_field(pos, np.zeros_like(pos), pair, PAPER)
    assert np.allclose(u[:, 0], 2 * (10.0 - pos[:, 0]))  # both hands pull toward north = 10
    rel = make_source({"kind": "hold", "relative_to": "centroid", "pos_ned": [0, 3.0, 0], "normal_ned": [0, 1, 0],
                       "vel_ned": [0, 1.0, 0]}, environment=Environment(), seed=0)
    vel = np.full(pos.shape, 2.0)
    p = rel.sample(0.0, view(0.0, pos, vel)).right
    assert np.allclose(p.pos_ned, pos.mean(0) + [0, 3, 0]) and np.allclose(p.vel_ned, [2, 3, 2])
    assert make_source({"kind": "none"}, environment=Environment(), seed=0).sample(1.0, view(1.0, pos)).right.weight == 0.0


# -- canyon -----------------------------------------------------------------------------------
WALL = Wall(north_m=60.0, thickness_m=4.0, gap_east_min_m=16.0, gap_east_max_m=24.0)
CANYON_ENV = Environment(ground=True, ceiling_d_m=-60.0, walls=(WALL,))
CANYON_PARAMS = CouzinParams(r_r=1.0, dr_o=6.0, dr_a=14.0, speed_m_s=3.0)


def canyon_samples(cfg_extra=None, seconds=12.0, dt=0.1):
    src = make_source({"kind": "canyon", **(cfg_extra or {})}, environment=CANYON_ENV, seed=0)
    pos0 = blob(centre=(0.0, 0.0, -20.0))
    vel = np.tile([3.0, 0.0, 0.0], (len(pos0), 1))
    out = []
    for k in range(int(seconds / dt)):
        t = k * dt
        pos = pos0 + [3.0 * t, 0.0, 0.0]
        pair = src.sample(t, view(t, pos, vel, CANYON_ENV))
        out.append((t, pair, src.anchor.update(t, None)[0]))  # anchor as of this sample
    return out, src


def test_canyon_reacts_only_after_its_latency_and_fades_in():
    samples, _ = canyon_samples({"latency_s": 0.3, "start_s": 1.0, "fade_in_s": 0.5}, seconds=3.0)
    w = {round(t, 1): pair.right.weight for t, pair, _ in samples}
    assert w[1.0] == 0.0 and w[1.2] == 0.0  # engaged at 1.0 s, acted on 0.3 s later
    assert w[1.4] > 0.0 and w[1.8] == pytest.approx(1.0)


def test_canyon_hands_respect_speed_limit_and_workspace():
    samples, src = canyon_samples({"hand_speed_m_s": 0.5, "workspace_half_m": [0.3, 0.3, 0.3], "latency_s": 0.0},
                                  seconds=8.0)
    c = src.calibration
    prev = None
    for t, pair, anchor in samples:
        hand = c.position_to_tracking(pair.right.pos_ned, anchor)
        assert (np.abs(hand) <= 0.3 + 1e-9).all()  # reach
        if prev is not None:
            assert np.linalg.norm(hand - prev) <= 0.5 * 0.1 + 1e-9  # hand speed
        prev = hand
    # approaching: the pushing plane is tilted toward the gap (east of the swarm), ahead of it
    t, pair, _ = samples[-1]
    assert pair.right.normal_ned[0] > 0.5 and pair.right.normal_ned[1] > 0.1
    assert pair.right.active_weight == 1.0


def test_canyon_near_the_wall_uses_a_lateral_plane_at_the_gap_centre():
    src = make_source({"kind": "canyon", "latency_s": 0.0, "fade_in_s": 0.0}, environment=CANYON_ENV, seed=0)
    pos = blob(centre=(45.0, 15.0, -20.0))  # near the wall, west of the gap, too wide to fit
    vel = np.tile([3.0, 0.0, 0.0], (len(pos), 1))
    for k in range(40):
        pair = src.sample(k * 0.1, view(k * 0.1, pos, vel, CANYON_ENV))
    assert src.phase == "align"
    assert abs(pair.left.normal_ned[1]) == pytest.approx(1.0)
    assert pair.left.pos_ned[1] == pytest.approx(20.0, abs=1e-6)  # gap centre line
    assert abs(pair.right.normal_ned[0]) == pytest.approx(1.0)
    assert pair.right.pos_ned[0] <= WALL.north_min_m - 6.0 + 1e-6  # waits short of the wall
    u = influence_field(pos, vel, pair, PAPER)
    assert (np.sign(u[:, 1]) == np.sign(20.0 - pos[:, 1])).all()  # pulled toward the gap line


@pytest.mark.parametrize("seed", [1, 2])
def test_canyon_operator_gets_16_agents_through_and_alpha_zero_does_not(seed):
    cfg = {"kind": "canyon"}
    kw = dict(env=CANYON_ENV, params=CANYON_PARAMS, spawn_sd=3.0, seed=seed)
    _, s5 = rollout(cfg, PAPER, 40.0, **kw)
    _, s0 = rollout(cfg, PAPER.with_(alpha=0.0), 40.0, **kw)
    assert (s5.pos_ned[:, 0] > WALL.north_max_m).sum() == 16
    assert (s0.pos_ned[:, 0] > WALL.north_max_m).sum() == 0


def test_canyon_needs_a_wall():
    with pytest.raises(OperatorConfigError, match="wall_index"):
        make_source({"kind": "canyon"}, environment=Environment(), seed=0)


def test_canyon_operator_works_from_the_far_side_too():
    _, s = rollout({"kind": "canyon"}, PAPER, 60.0, env=CANYON_ENV, params=CANYON_PARAMS,
                   spawn_centre=(110.0, -10.0, -20.0), spawn_sd=3.0, seed=1)  # north of the wall, heading away
    assert (s.pos_ned[:, 0] < WALL.north_min_m).sum() == 16


def test_canyon_keeps_pushing_once_the_swarm_fits_a_narrower_gap():
    # 6 m gap, wall 40 m ahead: without push hysteresis the swarm was held at the standoff,
    # milled, spread again and never went through (seed 1)
    wall = Wall(north_m=40.0, thickness_m=4.0, gap_east_min_m=17.0, gap_east_max_m=23.0)
    env = Environment(ground=True, ceiling_d_m=-60.0, walls=(wall,))
    _, s = rollout({"kind": "canyon"}, PAPER, 60.0, env=env, params=CANYON_PARAMS, spawn_sd=3.0, seed=1)
    assert (s.pos_ned[:, 0] > wall.north_max_m).sum() == 16
