"""Scripted operators: ``none``, ``hold``, ``pulse`` (the paper's Fig. 4) and ``canyon`` (``shepherd``
lives in shepherd.py).

All are deterministic functions of (time, view, seed). ``pulse`` and ``hold`` write world planes
directly; ``canyon`` is a stand-in for a person: it moves two virtual hands in tracking space
(reaction delay, hand-speed limit, bounded reach) and goes through the same calibration and
fading code as a real Vive.

Influence law reminder (gcs.influence, restoring sign): per hand
``u_i = -w [B((n.(v_i - v_c)) n) + K((n.(x_i - x_c)) n)]``: a plane pulls agents toward itself
along its normal, and the normal's sign does not matter.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.types import ControllerPair, ControllerPose, Environment, SwarmView, Wall, idle_pose

from .base import OperatorConfigError
from .calibration import Calibration, CentroidAnchor, RawSample
from .fading import FadeSettings, HandFader
from .watch import EngageGate

__all__ = ["AXES", "CanyonOperator", "HoldOperator", "IdleOperator", "Pulse", "PulseOperator",
           "make_canyon", "make_hold", "make_none", "make_pulse"]

AXES: dict[str, np.ndarray] = {
    "north": np.array([1.0, 0.0, 0.0]), "south": np.array([-1.0, 0.0, 0.0]),
    "east": np.array([0.0, 1.0, 0.0]), "west": np.array([0.0, -1.0, 0.0]),
    "down": np.array([0.0, 0.0, 1.0]), "up": np.array([0.0, 0.0, -1.0]),
}


def _pair(hand: str, pose: ControllerPose, t_s: float) -> ControllerPair:
    if hand == "left":
        return ControllerPair(pose, idle_pose(t_s))
    if hand == "right":
        return ControllerPair(idle_pose(t_s), pose)
    return ControllerPair(pose, pose)


# -- none -------------------------------------------------------------------------------------
class IdleOperator:
    name = "none"

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        return ControllerPair.idle(t_s)

    def close(self) -> None:
        pass


def make_none(cfg: Mapping[str, Any], *, environment: Environment, seed: int) -> IdleOperator:
    return IdleOperator()


# -- hold -------------------------------------------------------------------------------------
class HoldOperator:
    """A fixed plane (or one riding on the centroid) between ``start_s`` and ``stop_s``."""

    name = "hold"

    def __init__(self, pos_ned: np.ndarray, normal_ned: np.ndarray, vel_ned: np.ndarray, *,
                 hands: str = "right", relative_to: str = "world", start_s: float = 0.0,
                 stop_s: float = math.inf) -> None:
        if not np.linalg.norm(normal_ned) > 0:
            raise OperatorConfigError("operator.normal_ned (kind 'hold'): expected a non-zero vector")
        self.pos_ned, self.normal_ned = np.asarray(pos_ned, float), np.asarray(normal_ned, float)
        self.vel_ned = np.asarray(vel_ned, float)
        self.hands, self.relative_to, self.start_s, self.stop_s = hands, relative_to, start_s, stop_s

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        if not (self.start_s <= t_s < self.stop_s):
            return ControllerPair.idle(t_s)
        pos, vel = self.pos_ned, self.vel_ned
        if self.relative_to == "centroid":
            pos, vel = pos + view.centroid_ned, vel + view.centroid_vel_ned
        return _pair(self.hands, ControllerPose(pos, self.normal_ned, vel, True, True, t_s, 1.0), t_s)

    def close(self) -> None:
        pass


def make_hold(cfg: Mapping[str, Any], *, environment: Environment, seed: int) -> HoldOperator:
    return HoldOperator(np.array(cfg["pos_ned"]), np.array(cfg["normal_ned"]), np.array(cfg["vel_ned"]),
                        hands=cfg["hands"], relative_to=cfg["relative_to"], start_s=cfg["start_s"],
                        stop_s=cfg["stop_s"])


# -- pulse ------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Pulse:
    start_s: float
    width_s: float
    amplitude_m: float

    @property
    def end_s(self) -> float:
        return self.start_s + self.width_s


class PulseOperator:
    """Pulse-like influence along one axis (the paper's Fig. 4).

    During pulse k (``start_s <= t < start_s + width_s``) the chosen hand holds a plane with
    normal ``axis`` through ``anchor + amplitude_m * axis``, where ``anchor = c0 + follow (c - c0)``
    (``c`` the centroid, ``c0`` the centroid when the pulse began) and the plane moves at
    ``follow`` times the centroid's velocity. ``follow = 1``: the plane rides on the centroid and
    pushes equally hard for the whole pulse (as described next); ``follow = 0``: the plane stays
    where the pulse put it, and the push fades as the swarm reaches it. With ``follow = 1`` and
    the restoring law each agent gets
    ``u_i = w [K (amplitude - (x_i - c).axis) axis - B ((v_i - v_c).axis) axis]`` (for diagonal K,
    B), whose swarm mean is exactly ``w * amplitude * K`` along the axis: positive amplitude
    pushes along +axis. ``w`` ramps linearly 0 -> 1 over ``ramp_s`` at the start and back to 0
    over ``ramp_s`` before the end (capped at half the width). Outside pulses the hand is
    disengaged (u = 0).
    """

    name = "pulse"

    def __init__(self, axis: np.ndarray, pulses: list[Pulse], *, ramp_s: float = 0.2, hand: str = "right",
                 follow: float = 0.0) -> None:
        self.axis = np.asarray(axis, float) / np.linalg.norm(axis)
        self.pulses = sorted(pulses, key=lambda p: p.start_s)
        for a, b in zip(self.pulses, self.pulses[1:]):
            if b.start_s < a.end_s:
                raise OperatorConfigError(f"operator.times_s (kind 'pulse'): pulses at {a.start_s} s and {b.start_s} s overlap")
        self.ramp_s, self.hand, self.follow = ramp_s, hand, follow
        self._pulse_start: tuple[Pulse, np.ndarray] | None = None  # the running pulse and the centroid at its start

    def active(self, t_s: float) -> tuple[Pulse, float] | None:
        """The pulse running at ``t_s`` and its envelope weight, or None."""
        for p in self.pulses:
            if p.start_s <= t_s < p.end_s:
                ramp = min(self.ramp_s, p.width_s / 2)
                if ramp <= 0:
                    return p, 1.0
                w = min(1.0, (t_s - p.start_s) / ramp, (p.end_s - t_s) / ramp)
                return p, max(0.0, w)
        return None

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        hit = self.active(t_s)
        if hit is None or len(view.pos_ned) == 0:
            return ControllerPair.idle(t_s)
        p, w = hit
        if self._pulse_start is None or self._pulse_start[0] is not p:
            self._pulse_start = (p, view.centroid_ned.copy())
        c0 = self._pulse_start[1]
        # the plane rides on c0 + follow * (centroid - c0): follow = 1 moves it with the centroid,
        # follow = 0 holds it where the pulse put it, so the spring relaxes as the swarm arrives
        anchor = c0 + self.follow * (view.centroid_ned - c0)
        pose = ControllerPose(anchor + p.amplitude_m * self.axis, self.axis, self.follow * view.centroid_vel_ned,
                              True, w > 0.0, t_s, w)
        return _pair(self.hand, pose, t_s)

    def close(self) -> None:
        pass


def make_pulse(cfg: Mapping[str, Any], *, environment: Environment, seed: int) -> PulseOperator:
    times = cfg["times_s"]
    n = len(times)

    def per_pulse(key: str) -> list[float]:
        values = cfg[key]
        if len(values) == 1:
            return values * n
        if len(values) != n:
            raise OperatorConfigError(f"operator.{key} (kind 'pulse'): expected 1 or {n} values (one per times_s), got {len(values)}")
        return values

    widths, amps = per_pulse("widths_s"), per_pulse("amplitudes_m")
    if any(w <= 0 for w in widths):
        raise OperatorConfigError("operator.widths_s (kind 'pulse'): expected widths > 0")
    pulses = [Pulse(t, w, a) for t, w, a in zip(times, widths, amps)]
    return PulseOperator(AXES[cfg["axis"]], pulses, ramp_s=cfg["ramp_s"], hand=cfg["hand"], follow=cfg["follow"])


# -- canyon -----------------------------------------------------------------------------------
def frame_with_z(z_tracking: np.ndarray) -> np.ndarray:
    """A device rotation (columns X, Y, Z in tracking space) whose Z axis is ``z_tracking``."""
    z = np.asarray(z_tracking, float) / np.linalg.norm(z_tracking)
    up = np.array([0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def _turn_toward(rot: np.ndarray, z_target: np.ndarray, max_angle_rad: float) -> np.ndarray:
    """Turn a device frame so its Z axis moves toward ``z_target`` by at most ``max_angle_rad``."""
    z = rot[:, 2]
    cos = float(np.clip(z @ z_target, -1.0, 1.0))
    angle = math.acos(cos)
    if angle <= max_angle_rad:
        return frame_with_z(z_target)
    axis = np.cross(z, z_target)
    if np.linalg.norm(axis) < 1e-9:
        axis = rot[:, 1]
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    r = np.eye(3) + math.sin(max_angle_rad) * k + (1 - math.cos(max_angle_rad)) * (k @ k)
    return frame_with_z(r @ z)


@dataclass(frozen=True, slots=True)
class _Intent:
    t_s: float
    lateral_tracking: np.ndarray
    push_tracking: np.ndarray
    lateral_clutch: bool
    push_clutch: bool
    push_normal_tracking: np.ndarray


class CanyonOperator:
    """A human stand-in that flies the swarm's centroid to and through a wall's gap.

    All decisions are made on what the operator saw ``latency_s`` ago (docs/vr_input.md):

    * **approach**: far from the gap, the right hand holds one tilted plane (normal horizontal,
      toward the approach point ``lead_m`` before the standoff line on the gap's centre line,
      ``lead_m`` ahead of the centroid) and steers the swarm there; the left hand rests;
    * **align**: near the wall, the left hand holds a plane with normal east on the gap's centre
      line (centres and narrows the swarm) and the right hand a plane with normal north ``lead_m``
      ahead of the centroid, but no closer than ``lead_m`` before the wall's near face;
    * **push**: once every agent is within half the gap minus 1 m of the centre line, the north
      plane leads the swarm through (and keeps doing so unless an agent reaches 90 % of the
      half gap while the swarm is still more than 2 m short of the wall); the lateral hand
      squeezes with hysteresis;
    * **released**: once every agent is ``release_margin_m`` past the far face, both let go.

    Nudging (``nudge_off_s`` > 0): from ``start_s`` the clutches are held for ``nudge_on_s`` and
    let go for ``nudge_off_s``, again and again, as a person gives a swarm short nudges and watches
    it between them rather than holding it; the planes are still placed and moved while let go.

    The hands live in tracking space: targets are mapped through the calibration (scale, yaw,
    anchor), clamped to the workspace box (half extents forward/right/up around the rest point),
    and the hands move toward them at no more than ``hand_speed_m_s`` and turn at no more than
    ``hand_turn_deg_s``. The wall may be approached from either side.
    """

    name = "canyon"
    lateral_hand = "left"

    def __init__(self, wall: Wall, *, calibration: Calibration, anchor: CentroidAnchor, fade: FadeSettings,
                 start_s: float = 0.0, latency_s: float = 0.3, hand_speed_m_s: float = 1.0,
                 workspace_half_m: tuple[float, float, float] = (0.6, 0.6, 0.4), lead_m: float = 6.0,
                 release_margin_m: float = 3.0, tremor_m: float = 0.0, hand_turn_deg_s: float = 180.0,
                 nudge_on_s: float = math.inf, nudge_off_s: float = 0.0, engage_m_group: float = 0.0,
                 engage_hold_s: float = 10.0, seed: int = 0) -> None:
        self.wall, self.calibration, self.anchor = wall, calibration, anchor
        self.start_s, self.latency_s, self.hand_speed_m_s = start_s, latency_s, hand_speed_m_s
        self.workspace_half_m = np.asarray(workspace_half_m, float)
        self.lead_m, self.release_margin_m, self.tremor_m = lead_m, release_margin_m, tremor_m
        self.hand_turn_deg_s = hand_turn_deg_s
        self.nudge_on_s, self.nudge_off_s = nudge_on_s, nudge_off_s
        self.gate = EngageGate(engage_m_group, engage_hold_s)
        self.rng = np.random.default_rng(seed)
        self.faders = {"lateral": HandFader(fade), "push": HandFader(fade)}
        self.hands = {"lateral": calibration.reference_tracking.copy(), "push": calibration.reference_tracking.copy()}
        self.rot = {"lateral": frame_with_z(calibration.direction_to_tracking(AXES["east"])),
                    "push": frame_with_z(calibration.direction_to_tracking(AXES["north"]))}
        self._intents: collections.deque[_Intent] = collections.deque()
        self._t: float | None = None
        self.direction: float | None = None  # +1: travelling north, -1: south
        self.released = False
        self.lateral_on = True
        self.pushing = False
        self.phase = "idle"

    # the workspace box is in the operator frame (forward, right, up) around the rest point
    def _clamp(self, hand_tracking: np.ndarray) -> np.ndarray:
        c = self.calibration
        # operator frame = the world offset turned back by the calibration's yaw
        rel_world = c.scale * (c.rotation @ (hand_tracking - c.reference_tracking))
        yaw = math.radians(c.yaw_deg)
        fwd = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        right = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        op = np.array([rel_world @ fwd, rel_world @ right, -rel_world[2]]) / c.scale
        op = np.clip(op, -self.workspace_half_m, self.workspace_half_m)
        rel_world = c.scale * (op[0] * fwd + op[1] * right + np.array([0.0, 0.0, -op[2]]))
        return c.reference_tracking + c.rotation.T @ rel_world / c.scale

    def _decide(self, t_s: float, view: SwarmView, anchor_ned: np.ndarray) -> _Intent:
        c = self.calibration
        pos = view.pos_ned
        if len(pos) == 0:  # nothing to see: hands rest, clutch open
            rest = c.reference_tracking
            return _Intent(t_s, rest, rest, False, False, c.direction_to_tracking(AXES["north"]))
        centroid = view.centroid_ned
        wall = self.wall
        if self.direction is None:
            self.direction = 1.0 if centroid[0] < wall.north_m else -1.0
        sgn = self.direction
        near_face = wall.north_min_m if sgn > 0 else wall.north_max_m
        far_face = wall.north_max_m if sgn > 0 else wall.north_min_m
        if not self.released and (sgn * (pos[:, 0] - far_face) > self.release_margin_m).all():
            self.released = True
        gap_centre_e = 0.5 * (wall.gap_east_min_m + wall.gap_east_max_m)
        half_gap = 0.5 * (wall.gap_east_max_m - wall.gap_east_min_m)
        offsets = np.abs(pos[:, 1] - gap_centre_e)
        fit_m = max(half_gap - 1.0, 0.5 * half_gap)  # every agent this close to the centre line: fits
        # push once the swarm fits; keep pushing unless agents reach the gap's edges before the
        # swarm has entered it (hysteresis: a swarm held still mills and spreads again)
        if not self.pushing and bool((offsets < fit_m).all()):
            self.pushing = True
        elif self.pushing and bool((offsets > 0.9 * half_gap).any()) and sgn * (near_face - centroid[0]) > 2.0:
            self.pushing = False
        narrow = self.pushing
        # the lateral hand squeezes only as much as needed (hysteresis): engage when the swarm
        # no longer fits, relax once it is well inside, so agents are not crushed into a sheet
        if not (offsets < fit_m).all() or abs(centroid[1] - gap_centre_e) > 1.0:
            self.lateral_on = True
        elif (offsets < 0.5 * fit_m).all() and abs(centroid[1] - gap_centre_e) < 0.5:
            self.lateral_on = False
        standoff = near_face - sgn * self.lead_m
        aim = np.array([standoff - sgn * self.lead_m, gap_centre_e])  # where the approach heads
        to_aim = aim - centroid[:2]
        approach = not self.released and sgn * (aim[0] - centroid[0]) > 0 and float(np.linalg.norm(to_aim)) > self.lead_m
        if approach:
            # far from the wall: one tilted plane steers the swarm toward the gap's approach point
            # (one axis of compression only); the lateral hand rests
            normal = np.array([to_aim[0], to_aim[1], 0.0]) / float(np.linalg.norm(to_aim))
            push_world = anchor_ned + (centroid - anchor_ned) * np.array([1.0, 1.0, 0.0]) + self.lead_m * normal
            self.lateral_on = False
            self.phase = "approach"
        else:
            normal = AXES["north"]
            plane_n = centroid[0] + sgn * self.lead_m
            if not narrow:  # wait short of the wall until the swarm fits through the gap
                plane_n = min(plane_n, standoff) if sgn > 0 else max(plane_n, standoff)
            push_world = anchor_ned + np.array([plane_n - anchor_ned[0], 0.0, 0.0])
            self.phase = "released" if self.released else ("push" if narrow else "align")
        lateral_world = anchor_ned + np.array([0.0, gap_centre_e - anchor_ned[1], 0.0])
        if len(pos):
            self.gate.update(t_s, view)
        clutch = (t_s >= self.start_s) and self.gate.open and not self.released and self.nudging(t_s)
        return _Intent(t_s, c.position_to_tracking(lateral_world, anchor_ned),
                       c.position_to_tracking(push_world, anchor_ned), clutch and self.lateral_on, clutch,
                       c.direction_to_tracking(normal))

    def nudging(self, t_s: float) -> bool:
        """Inside an engaged window of the nudge cycle (always, with ``nudge_off_s`` = 0)."""
        if self.nudge_off_s <= 0.0 or not math.isfinite(self.nudge_on_s):
            return True
        start = max(self.start_s, self.gate.opened_at_s or 0.0)  # the cycle starts when the operator may engage
        return (t_s - start) % (self.nudge_on_s + self.nudge_off_s) < self.nudge_on_s

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        anchor_ned, anchor_vel = self.anchor.update(t_s, view.centroid_ned if len(view.pos_ned) else None)
        self._intents.append(self._decide(t_s, view, anchor_ned))
        # act on the newest intent at least latency_s old (the person's reaction delay)
        intent = None
        while self._intents and self._intents[0].t_s <= t_s - self.latency_s + 1e-9:
            intent = self._intents.popleft()
        if intent is not None:
            self._intents.appendleft(intent)  # keep it: it stays the current intent until a newer one ripens
        dt = 0.0 if self._t is None else max(t_s - self._t, 0.0)
        self._t = t_s
        poses = {}
        for key in ("lateral", "push"):
            old = self.hands[key]
            if intent is None:
                target, clutch = old, False
            else:
                lateral = key == "lateral"
                target = self._clamp(intent.lateral_tracking if lateral else intent.push_tracking)
                clutch = intent.lateral_clutch if lateral else intent.push_clutch
                if not lateral:
                    self.rot[key] = _turn_toward(self.rot[key], intent.push_normal_tracking,
                                                 math.radians(self.hand_turn_deg_s) * dt)
            step = target - old
            dist = float(np.linalg.norm(step))
            max_step = self.hand_speed_m_s * dt
            new = target if dist <= max_step else old + step * (max_step / dist)
            if self.tremor_m > 0:
                new = new + self.rng.normal(0.0, self.tremor_m, 3)
            vel = (new - old) / dt if dt > 0 else np.zeros(3)
            self.hands[key] = new
            raw = RawSample(new, self.rot[key], vel, True, clutch, t_s)
            poses[key] = self.faders[key].pose(t_s, raw, self.calibration, anchor_ned, anchor_vel)
        if self.lateral_hand == "left":
            return ControllerPair(poses["lateral"], poses["push"])
        return ControllerPair(poses["push"], poses["lateral"])

    def close(self) -> None:
        pass


def make_calibration(cfg: Mapping[str, Any]) -> tuple[Calibration, CentroidAnchor]:
    return (Calibration(scale=cfg["scale"], yaw_deg=cfg["yaw_deg"]),
            CentroidAnchor(cfg["anchor"], np.array(cfg["anchor_ned"]), cfg["anchor_smoothing_s"]))


def make_canyon(cfg: Mapping[str, Any], *, environment: Environment, seed: int) -> CanyonOperator:
    idx = cfg["wall_index"]
    if idx >= len(environment.walls):
        raise OperatorConfigError(
            f"operator.wall_index (kind 'canyon'): the environment has {len(environment.walls)} wall(s), got index {idx}")
    calibration, anchor = make_calibration(cfg)
    return CanyonOperator(environment.walls[idx], calibration=calibration, anchor=anchor,
                          fade=FadeSettings(cfg["fade_in_s"], cfg["fade_out_s"]), start_s=cfg["start_s"],
                          latency_s=cfg["latency_s"], hand_speed_m_s=cfg["hand_speed_m_s"],
                          workspace_half_m=tuple(cfg["workspace_half_m"]), lead_m=cfg["lead_m"],
                          release_margin_m=cfg["release_margin_m"], tremor_m=cfg["tremor_m"],
                          hand_turn_deg_s=cfg["hand_turn_deg_s"], nudge_on_s=cfg["nudge_on_s"],
                          nudge_off_s=cfg["nudge_off_s"], engage_m_group=cfg["engage_m_group"],
                          engage_hold_s=cfg["engage_hold_s"], seed=seed)
