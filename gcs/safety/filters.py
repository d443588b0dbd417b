"""Velocity-setpoint filters: geofence soft clamp, ground and ceiling, minimum separation, speed.

All functions take ``(N,3)`` arrays in world NED (m, m/s) and return new arrays; they never
modify their inputs. The laws, in one line each (docs/loop.md has the derivations):

* **fence** (box, ground, ceiling), per axis with distance ``s`` to a bound: the velocity towards
  the bound is limited to ``s / horizon`` so the vehicle cannot reach it sooner than ``horizon``
  seconds; outside (``s < 0``) that limit turns into an inward velocity ``|s| / horizon``, capped
  at ``restore_speed``.
* **separation**, per pair closer than ``guard``: the closing speed along the line between them
  is limited to ``(d - min_sep) / horizon`` (negative, i.e. an opening speed, once inside
  ``min_sep``); each vehicle takes half the excess, or all of it when the other is not commanded.
* **prediction under loss** (F8): a report ``age`` seconds old is dead-reckoned to now,
  ``pos + vel * min(age, max_age)``, before any law looks at it; and a vehicle whose link loses
  a fraction ``loss`` of its datagrams gets a separation margin ``|vel| * loss_time * loss/(1-loss)``
  (how far it flies in the time the expected run of lost reports and setpoints adds), so a pair
  aims for ``min_sep + buffer + margin_i + margin_j``. Age 0 and loss 0 give the law above.
* **walls** (the canyon): the same soft clamp, with per-vehicle bounds. A vehicle outside the
  gap's east range (less ``wall_margin_m``) has the wall's near face (less the margin) as a north
  or south bound; a vehicle in the slot has the gap's sides (less the margin) as east bounds.
  The swarm model steers around walls on its own, but it assumes it turns at once; a real
  vehicle lags its setpoint by about a second, and this bound is what keeps it out of the wall.
* **speed**: horizontal norm and vertical magnitude clipped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.safety._kernel import safety_kernel
from gcs.types import Environment

__all__ = ["SafetyConfig", "SafetyResult", "apply_safety", "apply_safety_reference", "clamp_speed", "dead_reckon",
           "fence_clamp", "loss_margin", "separation_filter", "wall_bounds"]


@dataclass(frozen=True, slots=True)
class SafetyConfig:
    fence_horizon_s: float = 1.5
    restore_speed_m_s: float = 1.5
    separation_horizon_s: float = 1.0
    separation_buffer_m: float = 0.25  # aim this far beyond min_separation (vehicles lag their setpoints)
    separation_guard_m: float = 4.0  # pairs further apart than this are not looked at
    lag_s: float = 0.5  # with measured velocities: positions are predicted this far ahead
    max_report_age_s: float = 1.0  # dead reckoning extrapolates a report at most this far
    loss_time_s: float = 0.3  # what one lost report or setpoint costs (report period + reaction), s
    max_loss: float = 0.75  # measured loss is clipped to this before it widens the margin
    max_speed_h_m_s: float = 8.0
    max_speed_v_m_s: float = 3.0
    wall_margin_m: float = 0.75  # keep this far from a wall's faces and the gap's sides
    iterations: int = 3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lag_s) and self.lag_s >= 0):
            raise ValueError(f"SafetyConfig.lag_s must be >= 0, got {self.lag_s!r}")
        if not (math.isfinite(self.separation_buffer_m) and self.separation_buffer_m >= 0):
            raise ValueError(f"SafetyConfig.separation_buffer_m must be >= 0, got {self.separation_buffer_m!r}")
        if not (math.isfinite(self.wall_margin_m) and self.wall_margin_m >= 0):
            raise ValueError(f"SafetyConfig.wall_margin_m must be >= 0, got {self.wall_margin_m!r}")
        for name in ("max_report_age_s", "loss_time_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"SafetyConfig.{name} must be a finite number >= 0, got {value!r}")
        if not (isinstance(self.max_loss, (int, float)) and 0 <= self.max_loss < 1):
            raise ValueError(f"SafetyConfig.max_loss must be in [0, 1), got {self.max_loss!r}")
        for name in ("fence_horizon_s", "restore_speed_m_s", "separation_horizon_s", "separation_guard_m",
                     "max_speed_h_m_s", "max_speed_v_m_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"SafetyConfig.{name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise ValueError(f"SafetyConfig.iterations must be an int >= 1, got {self.iterations!r}")


@dataclass(frozen=True, slots=True, eq=False)
class SafetyResult:
    vel_ned: np.ndarray  # (N,3) filtered setpoints
    fence_limited: np.ndarray  # (N,) bool: a fence/ground/ceiling bound changed this setpoint
    separation_limited: np.ndarray  # (N,) bool: the separation filter changed this setpoint
    speed_limited: np.ndarray  # (N,) bool
    outside_fence: np.ndarray  # (N,) bool: the vehicle is already beyond a bound
    min_pair_distance_m: float  # closest pair among present vehicles (inf if < 2)


def bounds_from_environment(env: Environment) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds (3,) in world NED implied by the geofence, ground and ceiling
    (``-inf``/``inf`` where there is none). The ground bound keeps ``ground_clearance_m``."""
    lo = np.full(3, -np.inf)
    hi = np.full(3, np.inf)
    if env.has_geofence:
        lo = np.array(env.geofence_min_ned, dtype=float)
        hi = np.array(env.geofence_max_ned, dtype=float)
    if env.ground:
        hi[2] = min(hi[2], env.ground_d_m - env.ground_clearance_m)
    if env.ceiling_d_m is not None:
        lo[2] = max(lo[2], env.ceiling_d_m)
    return lo, hi


def wall_bounds(pos_ned: np.ndarray, env: Environment, margin_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-vehicle (N,3) lower and upper bounds from the environment's walls (``±inf`` where a
    wall does not constrain that vehicle): a face for vehicles beside the gap, the gap's sides
    for vehicles in the slot."""
    p = np.asarray(pos_ned, dtype=float)
    lo = np.full(p.shape, -np.inf)
    hi = np.full(p.shape, np.inf)
    north, east = p[:, 0], p[:, 1]
    for wall in env.walls:
        gap_lo, gap_hi = wall.gap_east_min_m + margin_m, wall.gap_east_max_m - margin_m
        if gap_hi <= gap_lo:  # a gap narrower than twice the margin: treat the wall as solid
            gap_lo = gap_hi = 0.5 * (wall.gap_east_min_m + wall.gap_east_max_m)
        in_column = (east > gap_lo) & (east < gap_hi)
        south = north < wall.north_m
        beside = ~in_column
        hi[:, 0] = np.where(beside & south, np.minimum(hi[:, 0], wall.north_min_m - margin_m), hi[:, 0])
        lo[:, 0] = np.where(beside & ~south, np.maximum(lo[:, 0], wall.north_max_m + margin_m), lo[:, 0])
        in_slot = in_column & (north > wall.north_min_m - margin_m) & (north < wall.north_max_m + margin_m)
        lo[:, 1] = np.where(in_slot, np.maximum(lo[:, 1], gap_lo), lo[:, 1])
        hi[:, 1] = np.where(in_slot, np.minimum(hi[:, 1], gap_hi), hi[:, 1])
    return lo, hi


def fence_clamp(pos_ned: np.ndarray, vel_ned: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                horizon_s: float, restore_speed_m_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Soft clamp of velocities against an axis-aligned box, (3,) or per vehicle (N,3).
    Returns (vel, limited, outside)."""
    p = np.asarray(pos_ned, dtype=float)
    v = np.array(vel_ned, dtype=float)
    with np.errstate(invalid="ignore"):  # inf - inf never happens; inf bounds give inf limits
        s_hi = hi - p  # >= 0 inside
        s_lo = p - lo
        v_max = np.maximum(s_hi / horizon_s, -restore_speed_m_s)  # allowed velocity towards +
        v_min = np.minimum(-s_lo / horizon_s, restore_speed_m_s)  # allowed velocity towards -
    # a box thinner than the restoring law allows: stay put in that axis
    both = v_min > v_max
    with np.errstate(invalid="ignore"):
        mid = 0.5 * (v_max + v_min)
    v_max = np.where(both, mid, v_max)
    v_min = np.where(both, v_max, v_min)
    out = np.clip(v, v_min, v_max)
    limited = (out != v).any(axis=1)
    outside = ((s_hi < 0) | (s_lo < 0)).any(axis=1)
    return out, limited, outside


def separation_filter(pos_ned: np.ndarray, vel_ned: np.ndarray, min_sep_m: float, *,
                      commanded: np.ndarray | None = None, present: np.ndarray | None = None,
                      horizon_s: float = 1.0, guard_m: float = 4.0, iterations: int = 3,
                      margin_m: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Limit closing speeds between pairs. ``present``: vehicles whose position is known (they
    are avoided); ``commanded``: vehicles whose setpoint may change (others are treated as moving
    at ``vel_ned`` regardless); ``margin_m`` (N,): extra distance each vehicle adds to the
    separation of its pairs (pair i, j aims for ``min_sep_m + margin_i + margin_j``). Returns
    (vel, limited, min pair distance)."""
    p = np.asarray(pos_ned, dtype=float)
    v = np.array(vel_ned, dtype=float)
    n = len(p)
    present = np.ones(n, dtype=bool) if present is None else np.asarray(present, dtype=bool)
    commanded = present.copy() if commanded is None else (np.asarray(commanded, dtype=bool) & present)
    limited = np.zeros(n, dtype=bool)
    if n < 2 or present.sum() < 2:
        return v, limited, math.inf
    # squared distances by the Gram identity: one (N,N) product instead of an (N,N,3) difference
    q = np.where(present[:, None], p, 0.0)
    sq = np.einsum("ij,ij->i", q, q)
    d2 = np.maximum(sq[:, None] + sq[None, :] - 2.0 * (q @ q.T), 0.0)
    pair_ok = present[:, None] & present[None, :]
    np.fill_diagonal(pair_ok, False)
    d2 = np.where(pair_ok, d2, np.inf)
    min_pair = float(np.sqrt(d2.min()))
    margin = np.zeros(n) if margin_m is None else np.nan_to_num(np.maximum(np.asarray(margin_m, dtype=float), 0.0))
    reach = guard_m + 2.0 * float(margin.max(initial=0.0))
    ii, jj = np.nonzero(np.triu(d2 < reach * reach, 1))
    if not len(ii):
        return v, limited, min_pair
    diff_ij = p[jj] - p[ii]
    dist_ij = np.linalg.norm(diff_ij, axis=1)
    min_pair = float(min(min_pair, dist_ij.min()))  # exact where it matters (Gram rounding)
    d = np.maximum(dist_ij, 1e-6)
    e = diff_ij / d[:, None]  # unit vector i -> j
    coincident = dist_ij < 1e-6
    if coincident.any():  # split coincident pairs along a fixed, index-dependent direction
        ang = (ii[coincident] * 2.399963 + jj[coincident]) % (2 * math.pi)
        e[coincident] = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
    allowed = (d - min_sep_m - margin[ii] - margin[jj]) / horizon_s  # max closing speed (negative: must open)
    ci = commanded[ii]
    cj = commanded[jj]
    share_i = np.where(ci & cj, 0.5, np.where(ci, 1.0, 0.0))
    share_j = np.where(ci & cj, 0.5, np.where(cj, 1.0, 0.0))
    for _ in range(iterations):
        closing = np.einsum("kd,kd->k", v[ii] - v[jj], e)
        excess = np.maximum(closing - allowed, 0.0)
        if not (excess > 1e-9).any():
            break
        # Jacobi sum over pairs: a vehicle in several pairs takes every correction (errs on the
        # side of opening too much, never too little)
        corr = np.zeros_like(v)
        np.add.at(corr, ii, -(share_i * excess)[:, None] * e)
        np.add.at(corr, jj, (share_j * excess)[:, None] * e)
        changed = (np.abs(corr) > 1e-12).any(axis=1)
        v = v + corr
        limited |= changed
    return v, limited, min_pair


def clamp_speed(vel_ned: np.ndarray, max_h_m_s: float, max_v_m_s: float) -> tuple[np.ndarray, np.ndarray]:
    v = np.array(vel_ned, dtype=float)
    h = np.hypot(v[:, 0], v[:, 1])
    over = h > max_h_m_s
    v[over, :2] *= (max_h_m_s / h[over])[:, None]
    over_v = np.abs(v[:, 2]) > max_v_m_s
    v[:, 2] = np.clip(v[:, 2], -max_v_m_s, max_v_m_s)
    return v, over | over_v


def dead_reckon(pos_ned: np.ndarray, vel_ned: np.ndarray | None, age_s: np.ndarray | None,
                max_age_s: float) -> np.ndarray:
    """Positions reported ``age_s`` (N,) ago, carried to now at their velocities:
    ``pos + vel * clip(age, 0, max_age_s)`` (unknown velocity or age: the report as it is)."""
    p = np.asarray(pos_ned, dtype=float)
    if vel_ned is None or age_s is None:
        return p
    age = np.clip(np.nan_to_num(np.asarray(age_s, dtype=float), nan=0.0, posinf=max_age_s), 0.0, max_age_s)
    return p + np.nan_to_num(np.asarray(vel_ned, dtype=float)) * age[:, None]


def loss_margin(vel_ned: np.ndarray | None, loss: np.ndarray | None, config: SafetyConfig) -> np.ndarray | None:
    """Per-vehicle separation margin (N,) for a link losing ``loss`` of its datagrams: the
    distance flown at ``|vel|`` during the expected extra delay ``loss_time * loss / (1 - loss)``
    (a geometric run of lost reports or setpoints). None without loss figures."""
    if vel_ned is None or loss is None:
        return None
    q = np.clip(np.nan_to_num(np.asarray(loss, dtype=float), nan=0.0), 0.0, config.max_loss)
    speed = np.linalg.norm(np.nan_to_num(np.asarray(vel_ned, dtype=float)), axis=1)
    return speed * config.loss_time_s * q / (1.0 - q)


def apply_safety(pos_ned: np.ndarray, vel_ned: np.ndarray, env: Environment, config: SafetyConfig = SafetyConfig(),
                 *, commanded: np.ndarray | None = None, present: np.ndarray | None = None,
                 vel_meas_ned: np.ndarray | None = None, report_age_s: np.ndarray | None = None,
                 loss: np.ndarray | None = None) -> SafetyResult:
    """The whole layer, as :func:`apply_safety_reference` defines it, in one compiled call
    (``gcs.safety._kernel``; equal to the reference to rounding, which the property tests check)."""
    p_rep = _f64(pos_ned)
    v = _f64(vel_ned)
    n = len(p_rep)
    if p_rep.shape != (n, 3) or v.shape != (n, 3):
        raise ValueError(f"apply_safety needs (N,3) positions and velocities, got {p_rep.shape} and {v.shape}")
    has_meas = vel_meas_ned is not None
    meas = _f64(vel_meas_ned).reshape(n, 3) if has_meas else _EMPTY_3
    age = _f64(report_age_s).reshape(n) if report_age_s is not None else _EMPTY_1
    q = _f64(loss).reshape(n) if loss is not None else _EMPTY_1
    commanded_m = np.ones(n, dtype=bool) if commanded is None else _bool(commanded, n)
    present_m = np.ones(n, dtype=bool) if present is None else _bool(present, n)
    out = np.empty((n, 3))
    fence, sep, spd, outside = (np.empty(n, dtype=bool) for _ in range(4))
    min_pair = safety_kernel(p_rep, v, meas, has_meas, age, report_age_s is not None, q, loss is not None,
                             commanded_m, present_m, *tick_constants(env, config), out, fence, sep, spd, outside)
    out.setflags(write=False)
    return SafetyResult(out, fence, sep, spd, outside, float(min_pair))


def tick_constants(env: Environment, config: SafetyConfig) -> tuple:
    """``safety_kernel``'s arguments from ``lo_env`` to ``max_v_m_s``, in its order: what an
    environment and a configuration (both immutable) tell it."""
    lo_env, hi_env, walls = _environment_arrays(env)
    target_sep = env.min_separation_m + config.separation_buffer_m
    guard = max(config.separation_guard_m, 2.0 * target_sep)
    return (lo_env, hi_env, walls, float(config.wall_margin_m), float(config.max_report_age_s), float(config.lag_s),
            float(config.loss_time_s), float(config.max_loss), float(config.fence_horizon_s),
            float(config.restore_speed_m_s), float(target_sep), float(config.separation_horizon_s), float(guard),
            int(config.iterations), float(config.max_speed_h_m_s), float(config.max_speed_v_m_s))


def _environment_arrays(env: Environment) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kernel's view of an environment: its bounds and its walls as a (W,5) array, built
    once per Environment (immutable) rather than every tick."""
    cached = _ENV_CACHE.get(id(env))
    if cached is not None and cached[0] is env:
        return cached[1]
    lo, hi = bounds_from_environment(env)
    walls = (np.array([(w.north_m, w.north_min_m, w.north_max_m, w.gap_east_min_m, w.gap_east_max_m)
                       for w in env.walls], dtype=float).reshape(-1, 5) if env.walls else _NO_WALLS)
    if len(_ENV_CACHE) > 64:
        _ENV_CACHE.clear()
    _ENV_CACHE[id(env)] = (env, (lo, hi, walls))
    return lo, hi, walls


_ENV_CACHE: dict[int, tuple[Environment, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
_EMPTY_1 = np.zeros(0)
_EMPTY_3 = np.zeros((0, 3))
_NO_WALLS = np.zeros((0, 5))


def _f64(a: object) -> np.ndarray:
    """C-contiguous, writable float64 (the kernel's one specialisation; copied only when needed)."""
    arr = np.asarray(a, dtype=np.float64)
    if not (arr.flags.c_contiguous and arr.flags.writeable):
        arr = np.array(arr, dtype=np.float64, order="C")
    return arr


def _bool(a: object, n: int) -> np.ndarray:
    arr = np.asarray(a, dtype=bool)
    if arr.shape != (n,):
        arr = np.broadcast_to(arr, (n,))
    if not (arr.flags.c_contiguous and arr.flags.writeable):
        arr = np.array(arr, dtype=bool, order="C")
    return arr


def apply_safety_reference(pos_ned: np.ndarray, vel_ned: np.ndarray, env: Environment,
                           config: SafetyConfig = SafetyConfig(), *, commanded: np.ndarray | None = None,
                           present: np.ndarray | None = None, vel_meas_ned: np.ndarray | None = None,
                           report_age_s: np.ndarray | None = None, loss: np.ndarray | None = None) -> SafetyResult:
    """The whole layer (in numpy, law by law; :func:`apply_safety` is the compiled equivalent): fence, separation, the fence again (so that separation never pushes a
    vehicle through a bound), then the speed clip (which only shrinks magnitudes, keeping signs,
    so it cannot undo a fence limit). With ``report_age_s`` (N,) the reported positions are first
    dead-reckoned to now at ``vel_meas_ned``; with ``loss`` (N,) the separation of each vehicle's
    pairs is widened by its :func:`loss_margin`."""
    p_rep = np.asarray(pos_ned, dtype=float)
    v = np.asarray(vel_ned, dtype=float)
    n = len(p_rep)
    if p_rep.shape != (n, 3) or v.shape != (n, 3):
        raise ValueError(f"apply_safety needs (N,3) positions and velocities, got {p_rep.shape} and {v.shape}")
    p = dead_reckon(p_rep, vel_meas_ned, report_age_s, config.max_report_age_s)
    commanded_m = np.ones(n, dtype=bool) if commanded is None else np.asarray(commanded, dtype=bool)
    lo_env, hi_env = bounds_from_environment(env)
    if env.walls:
        lo_wall, hi_wall = wall_bounds(p, env, config.wall_margin_m)
        lo, hi = np.maximum(lo_env, lo_wall), np.minimum(hi_env, hi_wall)
    else:
        lo, hi = lo_env, hi_env
    v1, fence1, outside = fence_clamp(p, v, lo, hi, config.fence_horizon_s, config.restore_speed_m_s)
    target_sep = env.min_separation_m + config.separation_buffer_m
    guard = max(config.separation_guard_m, 2.0 * target_sep)
    # real vehicles reach a new setpoint only after a lag: judge pairs where they will be by then
    p_sep = p if vel_meas_ned is None else p + np.nan_to_num(np.asarray(vel_meas_ned, dtype=float)) * config.lag_s
    v2, sep, min_pair = separation_filter(p_sep, v1, target_sep, commanded=commanded_m, present=present,
                                          horizon_s=config.separation_horizon_s, guard_m=guard,
                                          iterations=config.iterations,
                                          margin_m=loss_margin(vel_meas_ned, loss, config))
    v3, fence2, _ = fence_clamp(p, v2, lo, hi, config.fence_horizon_s, config.restore_speed_m_s)
    v4, spd = clamp_speed(v3, config.max_speed_h_m_s, config.max_speed_v_m_s)
    # vehicles we do not command keep their input untouched
    out = np.where(commanded_m[:, None], v4, v)
    for arr in (out,):
        arr.setflags(write=False)
    return SafetyResult(out, (fence1 | fence2) & commanded_m, sep & commanded_m, spd & commanded_m, outside, min_pair)
