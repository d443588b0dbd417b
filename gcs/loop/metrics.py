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

__all__ = [
    "MetricsRecorder", "StepDetail", "TIMESERIES_COLUMNS", "TRAVERSE_WINDOW_S", "canyon_progress", "ks_statistic",
    "make_recorder", "neighbour_metrics_every_k", "settle_index",
]

TIMESERIES_COLUMNS = (
    "t", "p_group", "m_group", "centroid_n", "centroid_e", "centroid_d",
    "u_n", "u_e", "u_d", "alpha", "n_active", "min_nn_m", "safety_events",
    "left_engaged", "right_engaged", "yaw_mean_deg", "roll_mean_deg", "pitch_mean_deg",
    "autonomy_share", "influenced", "local_order", "n_groups", "yaw_arith_mean_deg",
    "largest_group", "wall_contacts", "yaw_resultant", "bank_mean_deg", "alpha_u_mean_norm", "bound_fraction",
    "turn_agreement", "intrusion",
)
# the goal of the canyon task: the gap's centre this far beyond the wall's far face
GOAL_BEYOND_M = 15.0
# a traversal counts when it happens within this long after the operator engaged (issue 18)
TRAVERSE_WINDOW_S = 180.0
GRAVITY_M_S2 = 9.80665
# per-agent arrays (nearest neighbour, zone counts) are kept for the twin comparison up to this many agents
RETENTION_AGENTS_MAX = 256
# the spawn transient: "before" starts once the order parameters have been calm for
# SETTLE_WINDOW_S (running s.d. of p_group and of m_group both below SETTLE_SD), and not before
# settle_min_s (two reversal times, 2 * 180 deg / theta, given by the backend)
SETTLE_WINDOW_S = 5.0
SETTLE_SD = 0.05
NN_SAMPLE_MAX = 256  # nearest-neighbour distances kept per measured tick (a stride through the agents)
NEIGHBOUR_METRICS_EVERY_N = 1000  # above this many agents, the neighbour metrics skip ticks


def neighbour_metrics_every_k(n_agents: int) -> int:
    """Every how many ticks the neighbour metrics (nearest neighbours, local order, groups)
    are computed: every tick up to NEIGHBOUR_METRICS_EVERY_N agents, then every k-th with k
    growing with N (k = 10 at 10 000 agents), so that their cost per tick stays bounded."""
    return max(1, -(-int(n_agents) // NEIGHBOUR_METRICS_EVERY_N))


def ks_statistic(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sample Kolmogorov-Smirnov statistic sup_x |F_a(x) - F_b(x)| (0: same distribution
    of values, 1: disjoint). Infinite values (an agent alone) are values like any other."""
    a = np.sort(np.asarray(a, dtype=float))
    b = np.sort(np.asarray(b, dtype=float))
    if a.size == 0 or b.size == 0:
        raise ValueError("ks_statistic needs two non-empty samples")
    x = np.concatenate([a, b])
    fa = np.searchsorted(a, x, side="right") / a.size
    fb = np.searchsorted(b, x, side="right") / b.size
    return float(np.max(np.abs(fa - fb)))


def settle_index(t_s: np.ndarray, p_group: np.ndarray, m_group: np.ndarray, min_s: float) -> int | None:
    """The first tick at or after ``min_s`` that ends a SETTLE_WINDOW_S window over which the
    s.d. of both p_group and m_group is below SETTLE_SD; None if the run never calms down."""
    t = np.asarray(t_s, dtype=float)
    if t.size == 0:
        return None
    k = np.arange(t.size)
    lo = np.searchsorted(t, t - SETTLE_WINDOW_S, side="left")  # window: ticks lo[k]..k
    calm = t >= max(float(min_s), float(t[0]) + SETTLE_WINDOW_S)
    for series in (p_group, m_group):
        x = np.asarray(series, dtype=float)
        c1 = np.concatenate([[0.0], np.cumsum(x)])
        c2 = np.concatenate([[0.0], np.cumsum(x * x)])
        n = k + 1 - lo
        mean = (c1[k + 1] - c1[lo]) / n
        var = (c2[k + 1] - c2[lo]) / n - mean * mean
        calm &= var < SETTLE_SD**2  # NaN (no agents) is never calm
    hits = np.flatnonzero(calm)
    return int(hits[0]) if hits.size else None


ATTITUDE_AXES = ("roll", "pitch", "yaw")


def _circular_mean_deg(angles_rad: np.ndarray) -> float:
    a = angles_rad[np.isfinite(angles_rad)]
    if a.size == 0:
        return float("nan")
    return float(np.degrees(np.arctan2(np.sin(a).mean(), np.cos(a).mean())))


def make_recorder(scenario: Any, n_agents: int, *, keep_trajectories: bool = True) -> MetricsRecorder:
    """The recorder a backend uses for ``scenario``: groups linked within r_a, local order
    within r_o, the spawn transient no shorter than two reversal times (2 * 180 deg / theta)."""
    params = scenario.couzin
    return MetricsRecorder(
        n_agents=n_agents, environment=scenario.environment, link_radius_m=params.r_a,
        keep_trajectories=bool(scenario.values["run.record_trajectories"]) and keep_trajectories,
        local_radius_m=params.r_o, neighbour_every_k=neighbour_metrics_every_k(n_agents),
        settle_min_s=2.0 * 180.0 / params.turn_rate_deg_s, speed_m_s=params.speed_m_s,
    )


@dataclass(frozen=True, eq=False)
class StepDetail:
    """What one step of the law did to each agent, as the recorder's influence metrics need it
    (``gcs.swarm.StepResult`` or ``gcs.loop.tick.TickOutput``); rows by agent slot."""

    desired_ned: np.ndarray  # (N,3) d_i, on the scale the influence was added to
    alpha_u_ned: np.ndarray  # (N,3) the alpha*u_i added
    bound: np.ndarray | None = None  # (N,) bool: a bound of the law binds
    zone_counts: np.ndarray | None = None  # (N,3) n_r, n_o, n_a
    turn_cos: np.ndarray | None = None  # (N,) turn agreement (NaN: not computed)


def intrusion(desired_ned: np.ndarray, alpha_u_ned: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Per active agent, |alpha(u_i - u_mean)| / (|d_i| + |alpha(u_i - u_mean)|): the part of
    the influence that distorts the agents' relative motion (a push the same for every agent
    gives 0; u_mean over the active agents). An agent with both zero counts 0."""
    d = np.asarray(desired_ned, dtype=float)[active]
    au = np.asarray(alpha_u_ned, dtype=float)[active]
    if len(au) == 0:
        return np.zeros(0)
    dev = np.linalg.norm(au - au.mean(axis=0), axis=1)
    den = np.linalg.norm(d, axis=1) + dev
    return np.divide(dev, den, out=np.zeros_like(dev), where=den > 0)


def _arithmetic_mean_yaw_deg(angles_rad: np.ndarray) -> float:
    """The plain mean of yaw angles wrapped into (-180, 180] deg: about 0 for a mill (headings
    all round), the heading of a parallel group away from +-180 (the paper's Fig. 7 reading)."""
    a = angles_rad[np.isfinite(angles_rad)]
    if a.size == 0:
        return float("nan")
    deg = np.degrees(np.arctan2(np.sin(a), np.cos(a)))
    deg = np.where(deg <= -180.0, deg + 360.0, deg)
    return float(deg.mean())


def _heading_arithmetic_mean_yaw_deg(heading_ned: np.ndarray, active: np.ndarray) -> float:
    """``_arithmetic_mean_yaw_deg`` of the active headings' yaw atan2(v_e, v_n), which already
    lies in [-180, 180] deg: only -180 is wrapped, without the sin/cos round trip (a third of
    the recorder's own time per tick at N = 10 000)."""
    h = np.asarray(heading_ned, dtype=float)
    if not active.all():
        h = h[active]
    deg = np.degrees(np.arctan2(h[:, 1], h[:, 0]))
    if not np.isfinite(deg).all():
        deg = deg[np.isfinite(deg)]
    if deg.size == 0:
        return float("nan")
    deg[deg <= -180.0] += 360.0
    return float(deg.mean())


def canyon_progress(pos_ned: np.ndarray, wall: Wall) -> np.ndarray:
    """(N,) int: -1 before the wall, 0 in its slab, +1 beyond it (north of its far face)."""
    north = pos_ned[:, 0]
    return np.where(north < wall.north_min_m, -1, np.where(north > wall.north_max_m, 1, 0))


@dataclass
class MetricsRecorder:
    """Collects a run tick by tick. ``keep_trajectories`` stores every position (small N only).

    ``link_radius_m`` links agents into groups (the backends pass r_a = r_r + dr_o + dr_a: two
    agents closer than that perceive each other); ``local_radius_m`` is the neighbourhood of
    the local order (the backends pass r_o = r_r + dr_o, the zone of orientation); the
    neighbour metrics (nearest neighbours, local order, groups) are computed every
    ``neighbour_every_k``-th tick (``neighbour_metrics_every_k``); ``settle_min_s`` is the
    earliest time the spawn transient may count as settled.
    """

    n_agents: int
    environment: Environment
    link_radius_m: float
    keep_trajectories: bool = True
    local_radius_m: float = 3.0
    neighbour_every_k: int = 1
    settle_min_s: float = 9.0
    rows: list[tuple[float, ...]] = field(default_factory=list)
    traj_t: list[float] = field(default_factory=list)
    traj_pos: list[np.ndarray] = field(default_factory=list)
    traj_heading: list[np.ndarray] = field(default_factory=list)
    nn_samples: dict[int, np.ndarray] = field(default_factory=dict)  # tick index -> sampled nn distances
    safety_total: int = 0
    min_separation_m: float = float("inf")
    passed_at_s: np.ndarray = field(init=False)
    breached_wall: np.ndarray = field(init=False)
    traverse_time_s: float | None = None
    speed_m_s: float = 3.0  # the agents' speed, for the bank a turn needs (bank_mean_deg)
    wall_contact_steps: int = 0
    influenced_agent_ticks: int = 0
    bound_agent_ticks: int = 0
    turn_cos_samples: list[np.ndarray] = field(default_factory=list)
    intrusion_samples: list[np.ndarray] = field(default_factory=list)
    agent_nn: dict[int, np.ndarray] = field(default_factory=dict)  # tick -> (n_agents,) float32, NaN inactive
    agent_zones: dict[int, np.ndarray] = field(default_factory=dict)  # tick -> (n_agents, 3) int16
    agent_yaw: list[np.ndarray] = field(default_factory=list)  # per tick (n_agents,) float32 deg, NaN inactive
    passed_far_at_s: float | None = None  # first time >= N - 1 agents were beyond the wall's far face at once
    _last_pos: np.ndarray | None = None
    _last_yaw: np.ndarray | None = None
    _last_t: float | None = None
    _last_act_sample: np.ndarray | None = None
    _approach: int | None = None
    _last_heading: np.ndarray | None = None
    _last_active: np.ndarray | None = None
    _first_centroid: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.passed_at_s = np.full(self.n_agents, np.nan)
        self.breached_wall = np.zeros(self.n_agents, dtype=bool)
        if int(self.neighbour_every_k) < 1:
            raise ValueError(f"MetricsRecorder.neighbour_every_k must be >= 1, got {self.neighbour_every_k!r}")

    def record(self, t_s: float, pos_ned: np.ndarray, heading_ned: np.ndarray, active: np.ndarray,
               u_mean_ned: np.ndarray, alpha: float, engaged: tuple[bool, bool] = (False, False),
               attitude_rpy_rad: np.ndarray | None = None, autonomy_share: float = 1.0,
               close_pairs: int | None = None, detail: StepDetail | None = None) -> None:
        """One tick. ``attitude_rpy_rad`` (N,3): the vehicles' own roll, pitch, yaw (sitl backend);
        without it the yaw is the heading's and roll and pitch are unknown (NaN).
        ``autonomy_share``: ``gcs.swarm.autonomy_share`` of the step that produced this tick.
        The tick counts as influenced when alpha > 0 and a hand contributes (``engaged``).
        ``close_pairs``: the pairs closer than the environment's minimum separation in these
        positions when the caller has them (``StepResult.close_pairs_before`` of the step that
        starts from them); None counts them here. ``detail``: what the step that produced this
        tick did to each agent (the influence metrics: bound, turn agreement, intrusion, zone
        counts); None: no influence metrics for this tick."""
        act = np.asarray(active, dtype=bool)
        tick = len(self.rows)
        order = swarm.order_parameters(pos_ned, heading_ned, act)
        p_group, m_group, centre = order.p_group, order.m_group, order.centroid_ned
        min_nn = local = n_groups = largest = float("nan")
        per_agent = self.n_agents <= RETENTION_AGENTS_MAX
        if tick % self.neighbour_every_k == 0:
            stats = swarm.neighbour_stats(pos_ned, heading_ned, act, self.link_radius_m, self.local_radius_m)
            nn = stats.nn_m  # inf beyond the link radius: "alone", one value for the KS
            if nn.size:
                min_nn = float(nn.min())
                if not np.isfinite(min_nn):  # nobody within the link radius of anyone
                    min_nn = float(swarm.nearest_neighbour_distances(pos_ned, act).min())
                self.min_separation_m = min(self.min_separation_m, min_nn)
                stride = -(-nn.size // NN_SAMPLE_MAX)
                self.nn_samples[tick] = nn[::stride].astype(np.float32)
                if per_agent:
                    row = np.full(self.n_agents, np.nan, dtype=np.float32)
                    row[np.flatnonzero(act)] = nn
                    self.agent_nn[tick] = row
            lo = stats.local_order[np.isfinite(stats.local_order)]
            local = float(lo.mean()) if lo.size else float("nan")
            n_groups = float(stats.n_groups)
            largest = float(stats.largest_group)
        if per_agent and detail is not None and detail.zone_counts is not None:
            self.agent_zones[tick] = np.asarray(detail.zone_counts).astype(np.int16)
        walls = swarm.solid_contacts(pos_ned, act, self.environment) if self.environment.walls else 0
        self.wall_contact_steps += walls
        yaw_res, bank = self._yaw_and_bank(t_s, heading_ned, act)
        influenced = bool(alpha > 0 and (engaged[0] or engaged[1]))
        au_norm = bound_frac = turn_med = intr_med = float("nan")
        if detail is not None and act.any():
            au = np.asarray(detail.alpha_u_ned, dtype=float)[act]
            au_norm = float(np.linalg.norm(au, axis=1).mean())
            if influenced:
                sample = slice(None, None, -(-int(act.sum()) // NN_SAMPLE_MAX))
                if detail.bound is not None:
                    b = np.asarray(detail.bound, dtype=bool)[act]
                    bound_frac = float(b.mean())
                    self.bound_agent_ticks += int(b.sum())
                self.influenced_agent_ticks += int(act.sum())
                intr = intrusion(detail.desired_ned, detail.alpha_u_ned, act)
                intr_med = float(np.median(intr))
                self.intrusion_samples.append(intr[sample].astype(np.float32))
                if detail.turn_cos is not None:
                    tc = np.asarray(detail.turn_cos, dtype=float)[act]
                    tc = tc[np.isfinite(tc)]
                    if tc.size:
                        turn_med = float(np.median(tc))
                        self.turn_cos_samples.append(tc[::-(-tc.size // NN_SAMPLE_MAX)].astype(np.float32))
        inside, pairs = swarm.safety_events(pos_ned, act, self.environment, count_pairs=close_pairs is None)
        self.safety_total += int(inside) + int(pairs if close_pairs is None else close_pairs)
        if self._first_centroid is None:
            self._first_centroid = centre.copy()
        self._canyon(t_s, pos_ned, act, centre)
        if per_agent:
            if attitude_rpy_rad is not None:
                yaw_row = np.degrees(np.asarray(attitude_rpy_rad, dtype=float)[:, 2])
            else:
                h = np.asarray(heading_ned, dtype=float)
                yaw_row = np.degrees(np.arctan2(h[:, 1], h[:, 0]))
            self.agent_yaw.append(np.where(act, yaw_row, np.nan).astype(np.float32))
        if attitude_rpy_rad is not None:
            att = np.asarray(attitude_rpy_rad, dtype=float)[act]
            roll, pitch, yaw = (_circular_mean_deg(att[:, k]) for k in range(3))
            yaw_arith = _arithmetic_mean_yaw_deg(att[:, 2])
        else:
            roll = pitch = float("nan")
            yaw = float(np.degrees(order.yaw_mean_rad))
            yaw_arith = _heading_arithmetic_mean_yaw_deg(heading_ned, act)
        self.rows.append((
            t_s, p_group, m_group, *centre, *np.asarray(u_mean_ned, dtype=float), alpha, int(act.sum()),
            min_nn, self.safety_total, int(engaged[0]), int(engaged[1]), yaw, roll, pitch,
            float(autonomy_share), int(influenced), local, n_groups, yaw_arith,
            largest, walls, yaw_res, bank, au_norm, bound_frac, turn_med, intr_med,
        ))
        if self.keep_trajectories:
            self.traj_t.append(t_s)
            self.traj_pos.append(np.array(pos_ned, dtype=np.float32))
            self.traj_heading.append(np.array(heading_ned, dtype=np.float32))
        self._last_pos, self._last_heading, self._last_active = pos_ned, heading_ned, act

    def _yaw_and_bank(self, t_s: float, heading_ned: np.ndarray, active: np.ndarray) -> tuple[float, float]:
        """The circular resultant length of the active agents' yaw (1: one heading, ~0: all
        round) and their mean bank angle for the turn each made since the last tick,
        atan(s psi_dot / g) in degrees (the roll a multirotor needs for it: the kinematic
        stand-in for the paper's roll), over a stride of at most NN_SAMPLE_MAX agents."""
        h = np.asarray(heading_ned, dtype=float)
        stride = -(-max(self.n_agents, 1) // NN_SAMPLE_MAX)
        yaw = np.arctan2(h[::stride, 1], h[::stride, 0])
        act = active[::stride]
        res = float(np.hypot(np.cos(yaw[act]).mean(), np.sin(yaw[act]).mean())) if act.any() else float("nan")
        bank = float("nan")
        if self._last_yaw is not None and self._last_t is not None and t_s > self._last_t and self._last_yaw.shape == yaw.shape:
            both = act & self._last_act_sample
            if both.any():
                rate = ((yaw[both] - self._last_yaw[both] + np.pi) % (2 * np.pi) - np.pi) / (t_s - self._last_t)
                bank = float(np.degrees(np.arctan(self.speed_m_s * rate / GRAVITY_M_S2)).mean())
        self._last_yaw, self._last_t, self._last_act_sample = yaw, t_s, act
        return res, bank

    def _canyon(self, t_s: float, pos_ned: np.ndarray, active: np.ndarray, centre: np.ndarray) -> None:
        if not self.environment.walls:
            return
        wall = self.environment.walls[0]
        self.breached_wall |= wall.contains(pos_ned) & active
        progress = canyon_progress(pos_ned, wall)
        if self._approach is None and active.any():  # the side the swarm starts on decides "beyond"
            self._approach = -1 if centre[0] < wall.north_m else 1
        beyond = progress == -(self._approach or -1)
        newly = beyond & np.isnan(self.passed_at_s) & ~self.breached_wall
        self.passed_at_s[newly] = t_s
        # agents that went through solid wall do not count as through the gap
        if self.passed_far_at_s is None and int((beyond & active & ~self.breached_wall).sum()) >= max(1, self.n_agents - 1):
            self.passed_far_at_s = t_s
        if self.traverse_time_s is None and centre[0] > wall.north_max_m and self.passed_fraction() >= 0.9:
            self.traverse_time_s = t_s

    def passed_fraction(self) -> float:
        ok = ~np.isnan(self.passed_at_s) & ~self.breached_wall
        return float(ok.mean()) if self.n_agents else 0.0

    def agent_yaw_deg(self) -> np.ndarray:
        """(T, N) each agent's yaw per tick in degrees (NaN: inactive); (T, 0) above
        RETENTION_AGENTS_MAX agents."""
        if not self.agent_yaw:
            return np.zeros((len(self.rows), 0), dtype=np.float32)
        return np.stack(self.agent_yaw)

    def timeseries(self) -> np.ndarray:
        return np.array(self.rows, dtype=float).reshape(-1, len(TIMESERIES_COLUMNS))

    def phases(self, influenced: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Tick masks of the phases ``before`` (autonomous, from the settled spawn transient to
        the first influenced tick), ``during`` (influenced ticks) and ``after`` (after the last
        influenced tick), and how the start of ``before`` was decided. Without influence the
        whole settled run is ``before``."""
        ts = self.timeseries()
        n = len(ts)
        idx = np.flatnonzero(influenced)
        first = int(idx[0]) if idx.size else n
        col = {name: ts[:, i] for i, name in enumerate(TIMESERIES_COLUMNS)}
        settled = settle_index(col["t"][:first], col["p_group"][:first], col["m_group"][:first], self.settle_min_s)
        rule = "calm"
        if settled is None:  # never calm before the influence: the later half of what there is
            settled, rule = first // 2, "second half"
        ticks = np.arange(n)
        masks = {
            "before": (ticks >= settled) & (ticks < first),
            "during": np.asarray(influenced, dtype=bool),
            "after": ticks > int(idx[-1]) if idx.size else np.zeros(n, dtype=bool),
        }
        info = {
            "settled_at_s": float(col["t"][settled]) if settled < n else None,
            "settle_rule": rule,
        }
        return masks, info

    def phase_means(self, influenced: np.ndarray) -> dict[str, Any]:
        """p_group, m_group and local_order before, during and after the influence (None where a
        phase is empty), and nn_ks_during: the KS statistic of the nearest-neighbour distances
        during the influence against those before it."""
        ts = self.timeseries()
        if ts.size == 0:
            return {}
        masks, info = self.phases(influenced)
        out: dict[str, Any] = dict(info)
        for label, mask in masks.items():
            for name in ("p_group", "m_group", "local_order"):
                values = ts[mask, TIMESERIES_COLUMNS.index(name)]
                values = values[np.isfinite(values)]
                out[f"{name}_{label}"] = float(values.mean()) if values.size else None
        share = ts[masks["during"], TIMESERIES_COLUMNS.index("autonomy_share")]
        share = share[np.isfinite(share)]
        out["autonomy_share_during"] = float(share.mean()) if share.size else None
        pooled = {label: self._pooled_nn(mask) for label, mask in masks.items()}
        for label in ("during", "after"):
            ok = pooled["before"].size and pooled[label].size
            out[f"nn_ks_{label}"] = ks_statistic(pooled[label], pooled["before"]) if ok else None
        for label, values in pooled.items():
            fin = values[np.isfinite(values)]
            out[f"nn_median_m_{label}"] = float(np.median(fin)) if fin.size else None
        return out

    def _pooled_nn(self, mask: np.ndarray) -> np.ndarray:
        parts = [v for k, v in self.nn_samples.items() if k < len(mask) and mask[k]]
        return np.concatenate(parts).astype(float) if parts else np.zeros(0)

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
        influence_on = col["influenced"] > 0
        n_groups = col["n_groups"][np.isfinite(col["n_groups"])]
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
            "autonomy_share_mean": float(np.nanmean(col["autonomy_share"])) if len(ts) else None,
            "n_groups_max": int(n_groups.max()) if n_groups.size else None,
            "n_groups_link_radius_m": float(self.link_radius_m),
            "local_order_radius_m": float(self.local_radius_m),
            "neighbour_metrics_every_k": int(self.neighbour_every_k),
            **self.phase_means(influence_on),
            **self.attitude_stats(influence_on),
        }
        summary.update(self.influence_summary())
        engaged_at = summary["engaged_at_s"]
        if self.environment.walls:
            ok = ~np.isnan(self.passed_at_s) & ~self.breached_wall
            centre_end = summary["centroid_end_ned"]
            at = self.passed_far_at_s
            summary["traversed_at_s"] = at
            summary["traverse_after_engage_s"] = None if at is None or engaged_at is None else at - engaged_at
            # the task as an event: N - 1 agents at once beyond the far face, within
            # TRAVERSE_WINDOW_S of the engagement (any time without an operator)
            summary["traversed"] = bool(at is not None and (engaged_at is None or at - engaged_at <= TRAVERSE_WINDOW_S))
            summary["beyond_at_end"] = bool(centre_end[0] > self.environment.walls[0].north_max_m and ok.mean() >= 0.9)
            summary["traverse_time_s"] = self.traverse_time_s
            summary["agents_passed"] = [bool(x) for x in ok]
            summary["agents_passed_fraction"] = float(ok.mean())
            summary["agents_breached_wall"] = int(self.breached_wall.sum())
            summary["goal_speed_m_s"] = self.goal_speed_m_s(engaged_at, at)
        else:
            summary["traversed"] = None
            summary["traversed_at_s"] = None
        summary["largest_group_share"] = self.largest_group_share(engaged_at, summary.get("traversed_at_s"))
        return summary

    def influence_summary(self) -> dict[str, Any]:
        """The figures of the influence no setting fixes (docs/maths.md, "Autonomy"): the
        engagement time, the share of influenced agent-ticks a bound of the law binds, the
        median turn agreement and intrusion over the influenced agent-ticks, and the
        agent-steps inside a solid."""
        ts = self.timeseries()
        engaged = (ts[:, TIMESERIES_COLUMNS.index("left_engaged")] > 0) | (ts[:, TIMESERIES_COLUMNS.index("right_engaged")] > 0)
        first = np.flatnonzero(engaged)
        bind = self.bound_agent_ticks / self.influenced_agent_ticks if self.influenced_agent_ticks else None
        turn = np.concatenate(self.turn_cos_samples) if self.turn_cos_samples else np.zeros(0)
        intr = np.concatenate(self.intrusion_samples) if self.intrusion_samples else np.zeros(0)
        return {
            "engaged_at_s": float(ts[first[0], 0]) if first.size else None,
            "influenced_agent_ticks": int(self.influenced_agent_ticks),
            "bound_bind_fraction": None if bind is None else float(bind),
            "turn_agreement": float(np.median(turn)) if turn.size else None,
            "intrusion_median": float(np.median(intr)) if intr.size else None,
            "wall_contact_agent_steps": int(self.wall_contact_steps),
        }

    def goal_speed_m_s(self, engaged_at_s: float | None, traversed_at_s: float | None) -> float | None:
        """How fast the centroid closed on the goal (the gap's centre, GOAL_BEYOND_M beyond the
        first wall's far face) from the engagement until the traversal or TRAVERSE_WINDOW_S
        later, whichever is first (m/s; the alpha curve's task figure, issue 18 item 6)."""
        ts = self.timeseries()
        if engaged_at_s is None or not len(ts) or not self.environment.walls:
            return None
        wall = self.environment.walls[0]
        goal = np.array([wall.north_max_m + GOAL_BEYOND_M, 0.5 * (wall.gap_east_min_m + wall.gap_east_max_m)])
        t = ts[:, 0]
        end = engaged_at_s + TRAVERSE_WINDOW_S if traversed_at_s is None else min(traversed_at_s, engaged_at_s + TRAVERSE_WINDOW_S)
        window = np.flatnonzero((t >= engaged_at_s) & (t <= end))
        if window.size < 2 or t[window[-1]] <= t[window[0]]:
            return None
        c = ts[:, [TIMESERIES_COLUMNS.index("centroid_n"), TIMESERIES_COLUMNS.index("centroid_e")]]
        d0, d1 = np.linalg.norm(c[window[0]] - goal), np.linalg.norm(c[window[-1]] - goal)
        return float((d0 - d1) / (t[window[-1]] - t[window[0]]))

    def largest_group_share(self, engaged_at_s: float | None, traversed_at_s: float | None) -> float | None:
        """Of the measured ticks from the engagement until the traversal (or TRAVERSE_WINDOW_S
        after the engagement, whichever is first), the share whose largest group (linked
        within the link radius) holds all but at most one of the active agents; None without
        an engagement."""
        if engaged_at_s is None:
            return None
        ts = self.timeseries()
        t = ts[:, 0]
        end = engaged_at_s + TRAVERSE_WINDOW_S
        if traversed_at_s is not None:
            end = min(end, traversed_at_s)
        window = (t >= engaged_at_s) & (t <= end)
        largest = ts[window, TIMESERIES_COLUMNS.index("largest_group")]
        n = ts[window, TIMESERIES_COLUMNS.index("n_active")]
        ok = np.isfinite(largest)
        if not ok.any():
            return None
        return float((largest[ok] >= n[ok] - 1).mean())

    def trajectories(self) -> dict[str, np.ndarray] | None:
        if not self.keep_trajectories or not self.traj_t:
            return None
        return {"t": np.array(self.traj_t), "pos_ned": np.stack(self.traj_pos), "heading_ned": np.stack(self.traj_heading)}
