"""``shepherd``: a scripted operator that watches the swarm and herds it through a wall's gap.

After the collect-and-drive rule of Strömbom et al. (2014, "Solving the shepherding problem:
heuristics for herding autonomous, interacting agents", J. R. Soc. Interface 11: 20140719),
adapted from one dog to two planes of influence. All decisions are made on the view of
``latency_s`` ago (a person's reaction delay):

* **collect** (the lateral hand): when the swarm is too wide for the gap's lane (an agent
  further than the half gap minus ``lane_margin_m`` from the lane's centre line) and it is
  within ``collect_range_m`` of the wall, a plane with its normal across the lane is held on
  the centre line, so the spring draws the outliers in; it lets go once every agent is a
  margin further inside (hysteresis);
* **drive** (the push hand): toward the goal (first an approach point ``standoff_m`` before
  the wall on the centre line, then a point ``goal_beyond_m`` past it), a plane whose normal is
  the goal direction is held ahead of the centroid, at the lead that makes the median push
  ``|alpha u_i|`` equal ``push_target`` (the operator computes the law for the planes it holds
  and the agents it sees, with the settings the console shows, ``SwarmView.tuning``), but
  never closer than ``clear_m`` ahead of the swarm's front (a plane through the swarm would
  pull its front back and squeeze it: with a spring that saturates, the push then stays at
  what the clear placement gives). It
  drives while the swarm's heading is off the goal by more than ``drive_on_deg`` or its
  progress toward the goal is below ``min_progress_m_s``, and lets go once the heading is
  within ``drive_off_deg`` and the progress twice that (dead-bands: no chatter);
* **never toward a face while agents are outside the lane**: within ``face_guard_m`` of the
  wall a drive with a component toward it waits until every agent is inside the lane;
* it engages only once the swarm has milled (``engage_m_group`` for ``engage_hold_s``,
  ``watch.EngageGate``), not before ``start_s``, and lets go of everything once every agent
  is ``release_margin_m`` past the far face.

The planes move at no more than ``plane_speed_m_s`` and turn at no more than
``plane_turn_deg_s`` (a hand's limits, in world units), and fade in and out as a hand's clutch
does. ``effort()`` reports what it did: each hand's duty cycle after engaging, the median
heading error while driving, the pushes it aimed for and achieved.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.influence import influence_terms
from gcs.types import ControllerPair, ControllerPose, Environment, SwarmView, Tuning, Wall

from .base import OperatorConfigError
from .calibration import RawSample
from .fading import FadeSettings, HandFader
from .watch import Delayed, EngageGate

__all__ = ["ShepherdOperator", "make_shepherd"]

_EAST = np.array([0.0, 1.0, 0.0])
_NO_ROT = np.eye(3)


@dataclass(frozen=True, slots=True)
class _Seen:
    t_s: float
    pos_ned: np.ndarray
    vel_ned: np.ndarray
    tuning: Tuning | None


@dataclass(frozen=True, slots=True)
class _Plan:
    pos_ned: np.ndarray
    normal_ned: np.ndarray
    clutch: bool


class _Plane:
    """One hand's plane: moves toward its target at a bounded speed and turn rate; fades."""

    def __init__(self, normal_ned: np.ndarray, speed_m_s: float, turn_deg_s: float, fade: FadeSettings) -> None:
        self.pos_ned: np.ndarray | None = None
        self.normal_ned = np.asarray(normal_ned, float)
        self.vel_ned = np.zeros(3)
        self.speed_m_s, self.turn_rad_s = speed_m_s, math.radians(turn_deg_s)
        self.fader = HandFader(fade)

    def move(self, t_s: float, dt: float, plan: _Plan) -> ControllerPose:
        if self.pos_ned is None:
            self.pos_ned = plan.pos_ned.copy()
        step = plan.pos_ned - self.pos_ned
        dist = float(np.linalg.norm(step))
        max_step = self.speed_m_s * dt
        new = plan.pos_ned.copy() if dist <= max_step else self.pos_ned + step * (max_step / dist)
        self.vel_ned = (new - self.pos_ned) / dt if dt > 0 else np.zeros(3)
        self.pos_ned = new
        self.normal_ned = _turn(self.normal_ned, plan.normal_ned, self.turn_rad_s * dt)
        weight = self.fader.step(t_s, RawSample(np.zeros(3), _NO_ROT, np.zeros(3), True, plan.clutch, t_s))
        return ControllerPose(self.pos_ned, self.normal_ned, self.vel_ned, True, weight > 0.0, t_s, weight)


def _turn(a: np.ndarray, b: np.ndarray, max_rad: float) -> np.ndarray:
    """Unit vector a turned toward unit b by at most max_rad (in their plane)."""
    cos = float(np.clip(a @ b, -1.0, 1.0))
    angle = math.acos(cos)
    if angle <= max_rad or angle < 1e-9:
        return b.copy()
    perp = b - cos * a
    n = float(np.linalg.norm(perp))
    if n < 1e-9:  # opposite: turn about the vertical
        perp = np.array([-a[1], a[0], 0.0])
        n = float(np.linalg.norm(perp)) or 1.0
    perp /= n
    return math.cos(max_rad) * a + math.sin(max_rad) * perp


class ShepherdOperator:
    name = "shepherd"

    def __init__(self, wall: Wall, *, start_s: float = 0.0, latency_s: float = 0.3, engage_m_group: float = 0.6,
                 engage_hold_s: float = 10.0, push_target: float = 0.5, lead_max_m: float = 20.0, clear_m: float = 1.0,
                 plane_speed_m_s: float = 10.0, plane_turn_deg_s: float = 90.0, standoff_m: float = 12.0,
                 goal_beyond_m: float = 15.0, lane_margin_m: float = 1.0, collect_range_m: float = 30.0,
                 face_guard_m: float = 10.0, drive_on_deg: float = 30.0, drive_off_deg: float = 10.0,
                 min_progress_m_s: float = 0.5, release_margin_m: float = 3.0, fade: FadeSettings | None = None,
                 ) -> None:
        if not (0.0 <= drive_off_deg <= drive_on_deg <= 180.0):
            raise OperatorConfigError("operator.drive_off_deg (kind 'shepherd'): expected 0 <= drive_off_deg <= drive_on_deg <= 180")
        self.wall = wall
        self.start_s, self.push_target, self.lead_max_m, self.clear_m = start_s, push_target, lead_max_m, clear_m
        self.standoff_m, self.goal_beyond_m, self.lane_margin_m = standoff_m, goal_beyond_m, lane_margin_m
        self.collect_range_m, self.face_guard_m = collect_range_m, face_guard_m
        self.drive_on_deg, self.drive_off_deg, self.min_progress_m_s = drive_on_deg, drive_off_deg, min_progress_m_s
        self.release_margin_m = release_margin_m
        self.gate = EngageGate(engage_m_group, engage_hold_s)
        self.seen: Delayed[_Seen] = Delayed(latency_s)
        fade = fade or FadeSettings()
        self.lateral = _Plane(_EAST, plane_speed_m_s, plane_turn_deg_s, fade)
        self.push = _Plane(np.array([1.0, 0.0, 0.0]), plane_speed_m_s, plane_turn_deg_s, fade)
        self.direction: float | None = None
        self.released = False
        self.collecting = False
        self.driving = False
        self.phase = "idle"
        self._t: float | None = None
        self._log: list[tuple[float, bool, bool, float, float]] = []  # t, collect, drive, heading error, push

    # -- what it sees -------------------------------------------------------------------------
    def _geometry(self, seen: _Seen) -> dict[str, Any]:
        pos, vel = seen.pos_ned, seen.vel_ned
        c = pos.mean(axis=0)
        w = self.wall
        if self.direction is None:
            self.direction = 1.0 if c[0] < w.north_m else -1.0
        sgn = self.direction
        near = w.north_min_m if sgn > 0 else w.north_max_m
        far = w.north_max_m if sgn > 0 else w.north_min_m
        e0 = 0.5 * (w.gap_east_min_m + w.gap_east_max_m)
        half = 0.5 * (w.gap_east_max_m - w.gap_east_min_m)
        offsets = np.abs(pos[:, 1] - e0)
        lead_to_face = float(np.min(sgn * (near - pos[:, 0])))  # the closest agent's distance to the near face
        return {"c": c, "v": vel.mean(axis=0), "sgn": sgn, "near": near, "far": far, "e0": e0, "half": half,
                "max_off": float(offsets.max()), "lead_to_face": lead_to_face,
                "past": bool((sgn * (pos[:, 0] - far) > self.release_margin_m).all())}

    def _goal(self, g: dict[str, Any]) -> np.ndarray:
        c, sgn = g["c"], g["sgn"]
        if sgn * (g["near"] - c[0]) > self.standoff_m + 1.0:
            return np.array([g["near"] - sgn * self.standoff_m, g["e0"], c[2]])
        return np.array([g["far"] + sgn * self.goal_beyond_m, g["e0"], c[2]])

    def _push_lead(self, seen: _Seen, normal: np.ndarray, lateral: ControllerPose | None) -> tuple[float, float]:
        """The lead ahead of the centroid at which the median |alpha u| of both planes is
        push_target (bisection), and the median reached; the largest lead when even it falls
        short, 0 when the lateral hand alone exceeds it."""
        tuning = seen.tuning
        if tuning is None or tuning.alpha == 0.0:
            return self.lead_max_m, math.nan
        c = seen.pos_ned.mean(axis=0)
        v = seen.vel_ned.mean(axis=0)
        other = lateral if lateral is not None else ControllerPose(np.zeros(3), _EAST, np.zeros(3), False, False, seen.t_s, 0.0)

        def push(lead: float) -> float:
            hand = ControllerPose(c + lead * normal, normal, v, True, True, seen.t_s, 1.0)
            u = influence_terms(seen.pos_ned, seen.vel_ned, ControllerPair(other, hand), tuning).u_ned
            return float(np.median(tuning.alpha * np.linalg.norm(u, axis=1)))

        # never through the swarm: the plane stays clear_m ahead of the agent farthest along it
        front = float(np.max((seen.pos_ned - c) @ normal))
        lo, hi = min(front + self.clear_m, self.lead_max_m), max(self.lead_max_m, front + self.clear_m)
        p_hi = push(hi)
        if p_hi <= self.push_target:
            return hi, p_hi
        if push(lo) >= self.push_target:
            return lo, push(lo)
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            if push(mid) < self.push_target:
                lo = mid
            else:
                hi = mid
        return hi, push(hi)

    # -- what it does -------------------------------------------------------------------------
    def _plan(self, seen: _Seen) -> tuple[_Plan, _Plan, float, float]:
        g = self._geometry(seen)
        c, v, sgn = g["c"], g["v"], g["sgn"]
        if g["past"]:
            self.released = True
        engaged_ok = self.gate.open and seen.t_s >= self.start_s and not self.released
        lane_edge = g["half"] - self.lane_margin_m
        near_wall = sgn * (g["near"] - c[0]) < self.collect_range_m
        if not self.collecting and g["max_off"] > lane_edge and near_wall:
            self.collecting = True
        elif self.collecting and (g["max_off"] < lane_edge - self.lane_margin_m or not near_wall):
            self.collecting = False
        lateral_plan = _Plan(np.array([c[0], g["e0"], c[2]]), _EAST, engaged_ok and self.collecting)
        goal = self._goal(g)
        to_goal = (goal - c) * np.array([1.0, 1.0, 0.0])
        normal = to_goal / max(float(np.linalg.norm(to_goal)), 1e-9)
        speed = float(np.hypot(v[0], v[1]))
        err = 180.0 if speed < 0.2 else math.degrees(math.acos(float(np.clip((v[:2] @ normal[:2]) / speed, -1, 1))))
        progress = float(v @ normal)
        if not self.driving and (err > self.drive_on_deg or progress < self.min_progress_m_s):
            self.driving = True
        elif self.driving and err < self.drive_off_deg and progress > 2.0 * self.min_progress_m_s:
            self.driving = False
        toward_face = sgn * normal[0] > 0.0 and g["lead_to_face"] < self.face_guard_m
        blocked = toward_face and g["max_off"] > lane_edge
        drive = engaged_ok and self.driving and not blocked
        lateral_pose = (ControllerPose(lateral_plan.pos_ned, _EAST, np.zeros(3), True, True, seen.t_s, 1.0)
                        if lateral_plan.clutch else None)
        lead, achieved = self._push_lead(seen, normal, lateral_pose) if drive else (self.lead_max_m, math.nan)
        push_plan = _Plan(c + lead * normal, normal, drive)
        self.phase = ("released" if self.released else "waiting" if not engaged_ok else
                      ("collect+drive" if self.collecting and drive else "collect" if self.collecting else
                       "drive" if drive else "blocked" if self.driving and blocked else "let go"))
        return lateral_plan, push_plan, err, achieved

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        if len(view.pos_ned):
            self.gate.update(t_s, view)
        seen = self.seen.push(t_s, _Seen(t_s, np.array(view.pos_ned, float), np.array(view.vel_ned, float), view.tuning))
        dt = 0.0 if self._t is None else max(t_s - self._t, 0.0)
        self._t = t_s
        if seen is None or len(seen.pos_ned) == 0:
            idle = _Plan(np.zeros(3), _EAST, False)
            lat_plan, push_plan, err, achieved = idle, _Plan(np.zeros(3), np.array([1.0, 0.0, 0.0]), False), math.nan, math.nan
        else:
            lat_plan, push_plan, err, achieved = self._plan(seen)
        left = self.lateral.move(t_s, dt, lat_plan)
        right = self.push.move(t_s, dt, push_plan)
        if self.gate.open:
            self._log.append((t_s, lat_plan.clutch, push_plan.clutch, err, achieved))
        return ControllerPair(left, right)

    def effort(self) -> dict[str, Any]:
        """What the operator did from the engagement on: each hand's duty cycle (share of the
        time its clutch was held), the median heading error while driving (deg), and the
        median push it aimed for (push_target) and reached."""
        if not self._log:
            return {"operator_engaged_at_s": None}
        rows = np.array(self._log, dtype=float)
        start = self.gate.opened_at_s
        keep = rows[:, 0] >= max(start or 0.0, self.start_s)
        rows = rows[keep] if keep.any() else rows
        driving = rows[:, 2] > 0
        err = rows[driving, 3]
        got = rows[driving, 4]
        got = got[np.isfinite(got)]
        return {
            "operator_engaged_at_s": start,
            "operator_duty_lateral": float(rows[:, 1].mean()),
            "operator_duty_push": float(rows[:, 2].mean()),
            "operator_duty_any": float(((rows[:, 1] > 0) | (rows[:, 2] > 0)).mean()),
            "operator_heading_error_deg_median": float(np.median(err)) if err.size else None,
            "operator_push_target": self.push_target,
            "operator_push_reached_median": float(np.median(got)) if got.size else None,
        }

    def close(self) -> None:
        pass


def make_shepherd(cfg: Mapping[str, Any], *, environment: Environment, seed: int) -> ShepherdOperator:
    idx = cfg["wall_index"]
    if idx >= len(environment.walls):
        raise OperatorConfigError(
            f"operator.wall_index (kind 'shepherd'): the environment has {len(environment.walls)} wall(s), got index {idx}")
    keys = ("start_s", "latency_s", "engage_m_group", "engage_hold_s", "push_target", "lead_max_m", "clear_m", "plane_speed_m_s",
            "plane_turn_deg_s", "standoff_m", "goal_beyond_m", "lane_margin_m", "collect_range_m", "face_guard_m",
            "drive_on_deg", "drive_off_deg", "min_progress_m_s", "release_margin_m")
    return ShepherdOperator(environment.walls[idx], fade=FadeSettings(cfg["fade_in_s"], cfg["fade_out_s"]),
                            **{k: cfg[k] for k in keys})
