"""Per-tick recording and the run's summary metrics, shared by every backend.

A backend feeds ``MetricsRecorder.record`` once per tick with what it knows (positions and
headings in world NED, which agents are active, the mean influence); the recorder keeps the
time series, the per-agent canyon bookkeeping and the trajectories, and ``summary`` turns them
into the ``metrics.json`` dictionary (writing it is the runner's, ``scenarios.output``). It lives
in ``gcs.loop`` because both backends need it: the kinematic one in ``scenarios`` and the sitl one
here, and imports run from ``scenarios`` down to ``gcs``, never up.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs import swarm
from gcs.types import Environment, Wall

__all__ = ["MetricsRecorder", "TIMESERIES_COLUMNS", "canyon_progress"]

TIMESERIES_COLUMNS = (
    "t", "p_group", "m_group", "centroid_n", "centroid_e", "centroid_d",
    "u_n", "u_e", "u_d", "alpha", "n_active", "min_nn_m", "safety_events",
    "left_engaged", "right_engaged", "yaw_mean_deg", "roll_mean_deg", "pitch_mean_deg",
)
ATTITUDE_AXES = ("roll", "pitch", "yaw")


def _circular_mean_deg(angles_rad: np.ndarray) -> float:
    a = angles_rad[np.isfinite(angles_rad)]
    if a.size == 0:
        return float("nan")
    return float(np.degrees(np.arctan2(np.sin(a).mean(), np.cos(a).mean())))


def canyon_progress(pos_ned: np.ndarray, wall: Wall) -> np.ndarray:
    """(N,) int: -1 before the wall, 0 in its slab, +1 beyond it (north of its far face)."""
    north = pos_ned[:, 0]
    return np.where(north < wall.north_min_m, -1, np.where(north > wall.north_max_m, 1, 0))


@dataclass
class MetricsRecorder:
    """Collects a run tick by tick. ``keep_trajectories`` stores every position (small N only)."""

    n_agents: int
    environment: Environment
    link_radius_m: float
    keep_trajectories: bool = True
    rows: list[tuple[float, ...]] = field(default_factory=list)
    traj_t: list[float] = field(default_factory=list)
    traj_pos: list[np.ndarray] = field(default_factory=list)
    traj_heading: list[np.ndarray] = field(default_factory=list)
    safety_total: int = 0
    min_separation_m: float = float("inf")
    passed_at_s: np.ndarray = field(init=False)
    breached_wall: np.ndarray = field(init=False)
    traverse_time_s: float | None = None
    _last_pos: np.ndarray | None = None
    _last_heading: np.ndarray | None = None
    _last_active: np.ndarray | None = None
    _first_centroid: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.passed_at_s = np.full(self.n_agents, np.nan)
        self.breached_wall = np.zeros(self.n_agents, dtype=bool)

    def record(self, t_s: float, pos_ned: np.ndarray, heading_ned: np.ndarray, active: np.ndarray,
               u_mean_ned: np.ndarray, alpha: float, engaged: tuple[bool, bool] = (False, False),
               attitude_rpy_rad: np.ndarray | None = None) -> None:
        """One tick. ``attitude_rpy_rad`` (N,3): the vehicles' own roll, pitch, yaw (sitl backend);
        without it the yaw is the heading's and roll and pitch are unknown (NaN)."""
        act = np.asarray(active, dtype=bool)
        p_group = swarm.polarisation(heading_ned, act)
        m_group = swarm.milling(pos_ned, heading_ned, act)
        centre = swarm.centroid(pos_ned, act)
        nn = swarm.nearest_neighbour_distances(pos_ned, act)
        min_nn = float(nn.min()) if nn.size else float("nan")
        if nn.size:
            self.min_separation_m = min(self.min_separation_m, min_nn)
        inside, close_pairs = swarm.safety_events(pos_ned, act, self.environment)
        self.safety_total += int(inside) + int(close_pairs)
        if self._first_centroid is None:
            self._first_centroid = centre.copy()
        self._canyon(t_s, pos_ned, act, centre)
        if attitude_rpy_rad is not None:
            att = np.asarray(attitude_rpy_rad, dtype=float)[act]
            roll, pitch, yaw = (_circular_mean_deg(att[:, k]) for k in range(3))
        else:
            h = np.asarray(heading_ned, dtype=float)[act]
            roll = pitch = float("nan")
            yaw = _circular_mean_deg(np.arctan2(h[:, 1], h[:, 0]))
        self.rows.append((
            t_s, p_group, m_group, *centre, *np.asarray(u_mean_ned, dtype=float), alpha, int(act.sum()),
            min_nn, self.safety_total, int(engaged[0]), int(engaged[1]), yaw, roll, pitch,
        ))
        if self.keep_trajectories:
            self.traj_t.append(t_s)
            self.traj_pos.append(np.array(pos_ned, dtype=np.float32))
            self.traj_heading.append(np.array(heading_ned, dtype=np.float32))
        self._last_pos, self._last_heading, self._last_active = pos_ned, heading_ned, act

    def _canyon(self, t_s: float, pos_ned: np.ndarray, active: np.ndarray, centre: np.ndarray) -> None:
        if not self.environment.walls:
            return
        wall = self.environment.walls[0]
        self.breached_wall |= wall.contains(pos_ned) & active
        beyond = canyon_progress(pos_ned, wall) == 1
        newly = beyond & np.isnan(self.passed_at_s) & ~self.breached_wall
        self.passed_at_s[newly] = t_s
        if self.traverse_time_s is None and centre[0] > wall.north_max_m and self.passed_fraction() >= 0.9:
            self.traverse_time_s = t_s

    def passed_fraction(self) -> float:
        ok = ~np.isnan(self.passed_at_s) & ~self.breached_wall
        return float(ok.mean()) if self.n_agents else 0.0

    def timeseries(self) -> np.ndarray:
        return np.array(self.rows, dtype=float).reshape(-1, len(TIMESERIES_COLUMNS))

    def phase_means(self, influence_active: np.ndarray) -> dict[str, Any]:
        """p_group/m_group before, during and after the influence was on (None if a phase is empty)."""
        ts = self.timeseries()
        if ts.size == 0 or not influence_active.any():
            return {}
        idx = np.flatnonzero(influence_active)
        before = np.arange(len(ts)) < idx[0]
        after = np.arange(len(ts)) > idx[-1]
        out: dict[str, Any] = {}
        for label, mask in (("before", before), ("during", influence_active), ("after", after)):
            for col in ("p_group", "m_group"):
                values = ts[mask, TIMESERIES_COLUMNS.index(col)]
                out[f"{col}_{label}"] = float(values.mean()) if values.size else None
        return out

    def attitude_stats(self, influence_active: np.ndarray) -> dict[str, Any]:
        """Mean and spread (s.d. over time) of the swarm-average roll, pitch and yaw (deg),
        over the run and, when there was influence, with and without it (the paper's Fig. 7)."""
        ts = self.timeseries()
        out: dict[str, Any] = {}
        if ts.size == 0:
            return out
        masks = {"": np.ones(len(ts), bool)}
        if influence_active.any() and (~influence_active).any():
            masks.update({"_influenced": influence_active, "_autonomous": ~influence_active})
        for axis in ATTITUDE_AXES:
            col = ts[:, TIMESERIES_COLUMNS.index(f"{axis}_mean_deg")]
            for suffix, mask in masks.items():
                values = col[mask & np.isfinite(col)]
                if values.size == 0:
                    continue
                if axis == "yaw":  # circular: mean direction, spread of the unwrapped series
                    mean = _circular_mean_deg(np.radians(values))
                    spread = float(np.degrees(np.unwrap(np.radians(values))).std())
                else:
                    mean, spread = float(values.mean()), float(values.std())
                out[f"{axis}_mean_deg{suffix}"] = mean
                out[f"{axis}_sd_deg{suffix}"] = spread
        return out

    def summary(self, *, steps: int, duration_s: float) -> dict[str, Any]:
        ts = self.timeseries()
        col = {name: ts[:, i] for i, name in enumerate(TIMESERIES_COLUMNS)}
        half = ts[:, 0] >= ts[-1, 0] / 2 if len(ts) else np.zeros(0, bool)
        assert self._last_pos is not None and self._last_heading is not None and self._last_active is not None
        final_active = self._last_active
        nn_final = swarm.nearest_neighbour_distances(self._last_pos, final_active)
        u_norm = np.linalg.norm(ts[:, 6:9], axis=1) * col["alpha"]
        influence_on = (u_norm > 1e-9) | (col["left_engaged"] > 0) | (col["right_engaged"] > 0)
        summary: dict[str, Any] = {
            "duration_s": duration_s,
            "steps": steps,
            "p_group_mean": float(col["p_group"][half].mean()),
            "m_group_mean": float(col["m_group"][half].mean()),
            "p_group_final": float(col["p_group"][-1]),
            "m_group_final": float(col["m_group"][-1]),
            "n_groups_final": int(swarm.count_groups(self._last_pos, final_active, self.link_radius_m)),
            "min_separation_m": None if not np.isfinite(self.min_separation_m) else float(self.min_separation_m),
            "safety_events": int(self.safety_total),
            "centroid_start_ned": [float(x) for x in (self._first_centroid if self._first_centroid is not None else np.zeros(3))],
            "centroid_end_ned": [float(x) for x in swarm.centroid(self._last_pos, final_active)],
            "nn_distance_quantiles_m": (
                {q: float(np.quantile(nn_final, float(q))) for q in ("0.05", "0.25", "0.5", "0.75", "0.95")} if nn_final.size else None
            ),
            "influence_active_fraction": float(influence_on.mean()) if len(ts) else 0.0,
            **self.phase_means(influence_on),
            **self.attitude_stats(influence_on),
        }
        if self.environment.walls:
            ok = ~np.isnan(self.passed_at_s) & ~self.breached_wall
            centre_end = summary["centroid_end_ned"]
            summary["traversed"] = bool(centre_end[0] > self.environment.walls[0].north_max_m and ok.mean() >= 0.9)
            summary["traverse_time_s"] = self.traverse_time_s
            summary["agents_passed"] = [bool(x) for x in ok]
            summary["agents_passed_fraction"] = float(ok.mean())
            summary["agents_breached_wall"] = int(self.breached_wall.sum())
        else:
            summary["traversed"] = None
        return summary

    def trajectories(self) -> dict[str, np.ndarray] | None:
        if not self.keep_trajectories or not self.traj_t:
            return None
        return {"t": np.array(self.traj_t), "pos_ned": np.stack(self.traj_pos), "heading_ned": np.stack(self.traj_heading)}
