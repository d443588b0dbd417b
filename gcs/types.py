"""Leaf data types shared by the maths, the loop, the console and the scenario runner.

Only numpy and the standard library are imported here. Every array-holding type is frozen,
holds read-only float copies, and has ``eq=False`` (array equality is not a bool); use the
explicit ``same_as`` methods where value comparison is needed.

Frames: the world frame is local NED (north, east, down; metres) with its origin at the
scenario's reference point, as PX4 uses it. Names carry frames and units (``pos_ned``,
``speed_m_s``).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

__all__ = [
    "CouzinParams",
    "ControllerPair",
    "DampingOn",
    "ControllerPose",
    "Environment",
    "InfluenceSign",
    "SwarmState",
    "SwarmView",
    "Tuning",
    "Wall",
    "frozen_array",
    "idle_pose",
]


_ALL = np.logical_and.reduce


def frozen_array(value: object, shape: tuple[int, ...] | None, what: str) -> np.ndarray:
    """Copy ``value`` into a finite, read-only float array of ``shape`` (None: any shape)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be numeric, got {value!r}") from exc
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got {arr.shape}")
    if not _ALL(np.isfinite(arr), axis=None):  # (ndarray.all goes through a Python wrapper)
        raise ValueError(f"{what} must be finite, got {arr!r}")
    arr.setflags(write=False)
    return arr


def _matrix3(value: object, what: str) -> np.ndarray:
    """A 3x3 matrix from a scalar (times I), a 3-vector (diagonal) or a 3x3 nested list."""
    arr = np.array(value, dtype=float) if not isinstance(value, np.ndarray) else value.astype(float)
    if arr.ndim == 0:
        arr = float(arr) * np.eye(3)
    elif arr.shape == (3,):
        arr = np.diag(arr)
    return frozen_array(arr, (3, 3), what)


class InfluenceSign(enum.StrEnum):
    """Which sign of the paper's eq. (7) (``controller_final``) to use; see docs/maths.md."""

    RESTORING = "restoring"  # u = -[B(...) + K(...)]: pulls agents toward the plane (default)
    LITERAL = "literal"  # u = +[B(...) + K(...)]: the sign as printed in the paper


class DampingOn(enum.StrEnum):
    """Whose velocity eq. (7)'s damper compares with the plane's (docs/maths.md)."""

    AGENT = "agent"  # each agent's own (eq. 7): damps relative motion, a mill's circulation too
    CENTROID = "centroid"  # the swarm's mean velocity, for every agent: a uniform macroscopic damper


def _optional_positive(value: object, what: str) -> float | None:
    """None for None or 0 (the bound is off); else a finite float > 0."""
    if value is None:
        return None
    x = float(value)  # type: ignore[arg-type]
    if not math.isfinite(x) or x < 0.0:
        raise ValueError(f"{what} must be finite and >= 0 (0 or None: off), got {value!r}")
    return x if x > 0.0 else None


@dataclass(frozen=True, slots=True, eq=False)
class Tuning:
    """What the operator tunes live: gain alpha (dimensionless), stiffness K (1/m), damping B (s/m).

    K and B accept a scalar (times identity), a 3-vector (diagonal) or a 3x3 matrix.
    ``stroke_m`` (l, m) and ``stroke_speed_m_s`` (v_s, m/s): the spring's and the damper's
    stroke; their terms saturate as l tanh(x/l) and v_s tanh(v/v_s) (None: linear, eq. 7 as
    printed). ``damping_on``: the damper compares each agent's velocity (eq. 7) or the
    swarm's mean velocity with the plane's. ``gate_repulsion``: no influence for an agent
    with a neighbour in its zone of repulsion (Couzin's repulsion priority kept).
    ``u_max``: an optional authority limit on the norm of each agent's alpha*u_i (units of the
    model's d_i); None = no limit. None of the bounds is the paper's (docs/maths.md).
    """

    alpha: float
    K: np.ndarray = field(default_factory=lambda: np.eye(3))
    B: np.ndarray = field(default_factory=lambda: 0.5 * np.eye(3))
    sign: InfluenceSign = InfluenceSign.RESTORING
    u_max: float | None = None
    stroke_m: float | None = None
    stroke_speed_m_s: float | None = None
    damping_on: DampingOn = DampingOn.AGENT
    gate_repulsion: bool = False

    def __post_init__(self) -> None:
        alpha = float(self.alpha)
        if not math.isfinite(alpha) or alpha < 0.0:
            raise ValueError(f"Tuning.alpha must be finite and >= 0, got {self.alpha!r}")
        object.__setattr__(self, "alpha", alpha)
        if self.u_max is not None:
            u_max = float(self.u_max)
            if not math.isfinite(u_max) or u_max <= 0.0:
                raise ValueError(f"Tuning.u_max must be finite and > 0 (or None), got {self.u_max!r}")
            object.__setattr__(self, "u_max", u_max)
        object.__setattr__(self, "stroke_m", _optional_positive(self.stroke_m, "Tuning.stroke_m"))
        object.__setattr__(self, "stroke_speed_m_s", _optional_positive(self.stroke_speed_m_s, "Tuning.stroke_speed_m_s"))
        object.__setattr__(self, "K", _matrix3(self.K, "Tuning.K"))
        object.__setattr__(self, "B", _matrix3(self.B, "Tuning.B"))
        object.__setattr__(self, "sign", InfluenceSign(self.sign))
        object.__setattr__(self, "damping_on", DampingOn(self.damping_on))
        object.__setattr__(self, "gate_repulsion", bool(self.gate_repulsion))

    def same_as(self, other: Tuning) -> bool:
        return (
            self.alpha == other.alpha
            and self.sign == other.sign
            and self.u_max == other.u_max
            and self.stroke_m == other.stroke_m
            and self.stroke_speed_m_s == other.stroke_speed_m_s
            and self.damping_on == other.damping_on
            and self.gate_repulsion == other.gate_repulsion
            and np.array_equal(self.K, other.K)
            and np.array_equal(self.B, other.B)
        )

    def with_(self, **changes: object) -> Tuning:
        """A copy with some fields replaced (validated again)."""
        values: dict[str, object] = {"alpha": self.alpha, "K": self.K, "B": self.B, "sign": self.sign,
                                     "u_max": self.u_max, "stroke_m": self.stroke_m,
                                     "stroke_speed_m_s": self.stroke_speed_m_s, "damping_on": self.damping_on,
                                     "gate_repulsion": self.gate_repulsion}
        values.update(changes)
        return Tuning(**values)  # type: ignore[arg-type]


NOISE_ORDERS = ("before_turn", "after_turn")


@dataclass(frozen=True, slots=True)
class CouzinParams:
    """Couzin et al. (2002) zonal model, as used by the seed paper's eqs. (1)-(4).

    Zones: repulsion within ``r_r``; orientation within ``r_r + dr_o``; attraction within
    ``r_r + dr_o + dr_a`` (metres). ``fov_deg`` is the field of perception (the blind volume is
    the cone of ``360 - fov_deg`` behind the agent). Each step of ``tau_s`` seconds the heading
    turns by at most ``turn_rate_deg_s * tau_s`` toward the desired direction, plus wrapped
    Gaussian angular noise of standard deviation ``noise_sd_rad``; agents move at ``speed_m_s``.
    """

    r_r: float = 1.0
    dr_o: float = 2.0
    dr_a: float = 14.0
    fov_deg: float = 270.0
    turn_rate_deg_s: float = 40.0
    speed_m_s: float = 3.0
    noise_sd_rad: float = 0.05
    tau_s: float = 0.1
    include_self_in_orientation: bool = True
    # d_i scaled as Couzin 2002 (unit) or as the seed's eqs. (1)-(4) print it (the raw sums)
    normalise_desired: bool = True
    # angular noise on the desired direction before the turn limit (Couzin 2002) or on the
    # heading after it ("after_turn", which can turn a step by more than theta*tau)
    noise_order: str = "before_turn"

    def __post_init__(self) -> None:
        if self.noise_order not in NOISE_ORDERS:
            raise ValueError(f"CouzinParams.noise_order must be one of {NOISE_ORDERS}, got {self.noise_order!r}")
        checks = {
            "r_r": self.r_r > 0,
            "dr_o": self.dr_o >= 0,
            "dr_a": self.dr_a >= 0,
            "fov_deg": 0 < self.fov_deg <= 360,
            "turn_rate_deg_s": self.turn_rate_deg_s > 0,
            "speed_m_s": self.speed_m_s >= 0,
            "noise_sd_rad": self.noise_sd_rad >= 0,
            "tau_s": self.tau_s > 0,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
                raise ValueError(f"CouzinParams.{name} out of range: {value!r}")

    @property
    def r_o(self) -> float:
        """Outer radius of the orientation zone (m)."""
        return self.r_r + self.dr_o

    @property
    def r_a(self) -> float:
        """Outer radius of the attraction zone: the perception range (m)."""
        return self.r_r + self.dr_o + self.dr_a

    @property
    def max_turn_rad(self) -> float:
        """Largest heading change in one step (rad)."""
        return math.radians(self.turn_rate_deg_s) * self.tau_s


@dataclass(frozen=True, slots=True, eq=False)
class SwarmState:
    """The model's state, one row per agent slot."""

    pos_ned: np.ndarray  # (N,3) m
    heading_ned: np.ndarray  # (N,3) unit vectors
    active: np.ndarray  # (N,) bool: slot in use and vehicle healthy
    t_s: float = 0.0

    def __post_init__(self) -> None:
        pos = frozen_array(self.pos_ned, None, "SwarmState.pos_ned")
        if pos.ndim != 2 or pos.shape[1] != 3:
            raise ValueError(f"SwarmState.pos_ned must be (N,3), got {pos.shape}")
        head = np.array(self.heading_ned, dtype=float)
        if head.shape != pos.shape or not np.isfinite(head).all():
            raise ValueError(f"SwarmState.heading_ned must be finite (N,3) like pos_ned, got {head.shape}")
        norms = np.linalg.norm(head, axis=1)
        if (norms == 0).any():
            raise ValueError("SwarmState.heading_ned rows must be non-zero")
        head = head / norms[:, None]
        head.setflags(write=False)
        active = np.array(self.active if self.active is not None else True, dtype=bool)
        active = np.broadcast_to(active, (pos.shape[0],)).copy()
        active.setflags(write=False)
        object.__setattr__(self, "pos_ned", pos)
        object.__setattr__(self, "heading_ned", head)
        object.__setattr__(self, "active", active)

    @classmethod
    def unchecked(cls, pos_ned: np.ndarray, heading_ned: np.ndarray, active: np.ndarray, t_s: float) -> SwarmState:
        """A state from arrays that already are what ``__post_init__`` would make: read-only,
        finite float (N,3) positions, headings exactly as it normalises them (each row divided
        by its ``np.linalg.norm``), a read-only (N,) bool mask. No copies and no checks: for
        ``gcs.swarm.step``, whose kernel produces them so (at N = 10 000 the checked path
        costs 0.3 ms of a 5 ms step)."""
        state = object.__new__(cls)
        object.__setattr__(state, "pos_ned", pos_ned)
        object.__setattr__(state, "heading_ned", heading_ned)
        object.__setattr__(state, "active", active)
        object.__setattr__(state, "t_s", float(t_s))
        return state

    @property
    def n(self) -> int:
        return int(self.pos_ned.shape[0])

    def vel_ned(self, speed_m_s: float) -> np.ndarray:
        """Velocities (N,3) m/s at constant speed along the headings."""
        return self.heading_ned * speed_m_s


@dataclass(frozen=True, slots=True, eq=False)
class ControllerPose:
    """One hand-held controller as the influence law sees it, in world NED.

    The plane of influence passes through ``pos_ned`` with unit normal ``normal_ned`` (the
    controller's local Z axis, mapped into the world). ``engaged`` is the clutch after fading:
    ``weight`` in [0, 1] scales this hand's contribution so that engaging and losing tracking
    fade in and out instead of jumping.
    """

    pos_ned: np.ndarray
    normal_ned: np.ndarray
    vel_ned: np.ndarray
    valid: bool
    engaged: bool
    t_s: float
    weight: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "pos_ned", frozen_array(self.pos_ned, (3,), "ControllerPose.pos_ned"))
        object.__setattr__(self, "vel_ned", frozen_array(self.vel_ned, (3,), "ControllerPose.vel_ned"))
        normal = np.array(self.normal_ned, dtype=float)
        # sqrt(n . n) is what np.linalg.norm computes for a vector, without its Python overhead
        norm = math.sqrt(normal.dot(normal)) if normal.shape == (3,) and normal.dtype == np.float64 else 0.0
        if not math.isfinite(norm) or norm == 0.0:
            raise ValueError(f"ControllerPose.normal_ned must be a finite non-zero 3-vector, got {self.normal_ned!r}")
        # an already-unit normal is kept bit for bit (re-normalising can move its last bit,
        # which would make a recorded session replay not quite identically)
        unit = normal if abs(norm - 1.0) <= 4 * np.finfo(float).eps else normal / norm
        object.__setattr__(self, "normal_ned", frozen_array(unit, (3,), "ControllerPose.normal_ned"))
        weight = float(self.weight)
        if not (0.0 <= weight <= 1.0):
            raise ValueError(f"ControllerPose.weight must be in [0, 1], got {self.weight!r}")
        object.__setattr__(self, "weight", weight)

    @property
    def active_weight(self) -> float:
        """The factor this hand's influence is multiplied by (0 when not valid or not engaged)."""
        return self.weight if (self.valid and self.engaged) else 0.0


def idle_pose(t_s: float = 0.0) -> ControllerPose:
    """A controller that contributes nothing (not tracked, not engaged)."""
    return ControllerPose(np.zeros(3), np.array([0.0, 0.0, 1.0]), np.zeros(3), False, False, t_s, 0.0)


class ControllerPair(NamedTuple):
    left: ControllerPose
    right: ControllerPose

    @staticmethod
    def idle(t_s: float = 0.0) -> ControllerPair:
        return ControllerPair(idle_pose(t_s), idle_pose(t_s))


@dataclass(frozen=True, slots=True)
class Wall:
    """A vertical wall across the flight path with one vertical slot (the paper's canyon).

    The wall fills ``north_m - thickness_m/2 <= n <= north_m + thickness_m/2`` for every east
    and every height, except the gap ``gap_east_min_m < e < gap_east_max_m``.
    """

    north_m: float
    thickness_m: float = 2.0
    gap_east_min_m: float = -4.0
    gap_east_max_m: float = 4.0

    def __post_init__(self) -> None:
        for name in ("north_m", "thickness_m", "gap_east_min_m", "gap_east_max_m"):
            if not math.isfinite(float(getattr(self, name))):
                raise ValueError(f"Wall.{name} must be finite")
        if self.thickness_m <= 0:
            raise ValueError(f"Wall.thickness_m must be > 0, got {self.thickness_m!r}")
        if self.gap_east_max_m <= self.gap_east_min_m:
            raise ValueError("Wall.gap_east_max_m must be greater than gap_east_min_m")

    @property
    def north_min_m(self) -> float:
        return self.north_m - self.thickness_m / 2

    @property
    def north_max_m(self) -> float:
        return self.north_m + self.thickness_m / 2

    def contains(self, pos_ned: np.ndarray) -> np.ndarray:
        """(N,) bool: which points lie inside the wall's solid part."""
        p = np.atleast_2d(pos_ned)
        in_slab = (p[:, 0] >= self.north_min_m) & (p[:, 0] <= self.north_max_m)
        in_gap = (p[:, 1] > self.gap_east_min_m) & (p[:, 1] < self.gap_east_max_m)
        return in_slab & ~in_gap


@dataclass(frozen=True, slots=True, eq=False)
class Environment:
    """Obstacles and limits in world NED. Obstacles repel with priority over the social rules.

    ``ground``: a floor at ``ground_d_m`` (down is positive, so agents fly at d < ground_d_m);
    ``ceiling_d_m``: a ceiling (None: none). ``geofence_min_ned``/``geofence_max_ned``: an
    axis-aligned box (None: none).
    ``min_separation_m``: closer than this to another agent is a safety event.
    ``wall_margin_m``: the clearance a solid keeps from an agent beyond what its turn needs (a
    solid is a repulsion neighbour within ``wall_margin_m + R (1 - sin beta)``, docs/swarm.md).
    """

    ground: bool = False
    ground_d_m: float = 0.0
    ground_clearance_m: float = 2.0
    ceiling_d_m: float | None = None
    geofence_min_ned: np.ndarray | None = None
    geofence_max_ned: np.ndarray | None = None
    walls: tuple[Wall, ...] = ()
    min_separation_m: float = 0.5
    wall_margin_m: float = 1.0

    def __post_init__(self) -> None:
        if (self.geofence_min_ned is None) != (self.geofence_max_ned is None):
            raise ValueError("Environment geofence needs both geofence_min_ned and geofence_max_ned")
        if self.geofence_min_ned is not None:
            lo = frozen_array(self.geofence_min_ned, (3,), "Environment.geofence_min_ned")
            hi = frozen_array(self.geofence_max_ned, (3,), "Environment.geofence_max_ned")
            if not (hi > lo).all():
                raise ValueError("Environment geofence_max_ned must exceed geofence_min_ned on every axis")
            object.__setattr__(self, "geofence_min_ned", lo)
            object.__setattr__(self, "geofence_max_ned", hi)
        object.__setattr__(self, "walls", tuple(self.walls))
        if self.min_separation_m < 0:
            raise ValueError("Environment.min_separation_m must be >= 0")
        if not (math.isfinite(self.wall_margin_m) and self.wall_margin_m >= 0):
            raise ValueError(f"Environment.wall_margin_m must be finite and >= 0, got {self.wall_margin_m!r}")
        if self.ceiling_d_m is not None and self.ground and self.ceiling_d_m >= self.ground_d_m:
            raise ValueError("Environment.ceiling_d_m must be above the ground (smaller d)")

    @property
    def has_geofence(self) -> bool:
        return self.geofence_min_ned is not None


@dataclass(frozen=True, slots=True, eq=False)
class SwarmView:
    """What an operator (scripted or human) can see of the swarm at time ``t_s``, world NED.

    Scripted operators (vr_input) steer on this; it holds no model internals.
    """

    t_s: float
    pos_ned: np.ndarray  # (N,3) m, active agents only
    vel_ned: np.ndarray  # (N,3) m/s, active agents only
    environment: Environment = field(default_factory=Environment)
    # the influence settings in force (alpha, K, B, strokes), as the console shows them to a
    # person: a scripted operator that regulates its push reads them here; None: unknown
    tuning: Tuning | None = None

    @property
    def centroid_ned(self) -> np.ndarray:
        # what ndarray.mean computes (the sum, then one division), without its Python wrapper
        return np.add.reduce(self.pos_ned, axis=0) / len(self.pos_ned) if len(self.pos_ned) else np.zeros(3)

    @property
    def centroid_vel_ned(self) -> np.ndarray:
        return self.vel_ned.mean(axis=0) if len(self.vel_ned) else np.zeros(3)
