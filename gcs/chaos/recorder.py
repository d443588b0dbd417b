"""What a fault's flight looked like: the tick listener that counts separation breaches and
geofence exits (``Recorder``), each vehicle's state at the end (``classify``), and the outcome's
common figures from them (``fill_outcome``)."""

from __future__ import annotations

import math

import numpy as np

from gcs.chaos.rig import FaultOutcome, chaos_environment
from gcs.chaos.wire import PositionTapFactory
from gcs.clock import clock_timeout
from gcs.link.enums import MavLandedState
from gcs.loop import Gcs, LoopSnapshot
from gcs.safety.filters import SafetyConfig, dead_reckon
from gcs.types import Environment
from px4_contract import FlightMode

__all__ = ["SAFE_MODES", "Recorder", "classify", "closest_pair_m", "fill_outcome", "recorder_for", "settle"]

SAFE_MODES = {int(FlightMode.AUTO_LOITER), int(FlightMode.AUTO_LAND), int(FlightMode.AUTO_RTL)}
_MAX_REPORT_AGE_S = SafetyConfig().max_report_age_s  # how far the safety layer carries a report, by default


def closest_pair_m(pos_ned: np.ndarray) -> float:
    """The smallest distance between two of the (N,3) positions (inf for fewer than two)."""
    if len(pos_ned) < 2:
        return math.inf
    d = np.linalg.norm(pos_ned[:, None, :] - pos_ned[None, :, :], axis=2)
    d[np.diag_indices_from(d)] = np.inf
    return float(d.min())


class Recorder:
    """Tick listener: separation, geofence, membership share (hostile sysids left out).

    Separation is read from the GCS's view (the positions that got through, as old as the loss
    makes them: ``min_sep``), from that view dead-reckoned by each position's age as the safety
    layer carries it (``view_dr_min_sep``), and, with a ``tap`` (:class:`PositionTapFactory` under the faults), from every
    report the vehicles sent: each vehicle's latest report carried to the tick at its reported
    velocity (10 Hz reports: under 0.1 s of dead reckoning), the *true* separation."""

    def __init__(self, env: Environment, ignore: set[int] | None = None, *,
                 tap: PositionTapFactory | None = None, max_report_age_s: float = _MAX_REPORT_AGE_S) -> None:
        """``max_report_age_s``: how far the GCS's safety layer carries a report (its
        ``SafetyConfig.max_report_age_s``; 0 in a rig without prediction)."""
        self.env = env
        self.max_report_age_s = max_report_age_s
        self.ignore = ignore or set()
        self.breaches = 0
        self.min_sep = math.inf
        self.tap = tap
        self.true_breaches = 0
        self.true_min_sep = math.inf
        self.view_dr_min_sep = math.inf
        self.outside: set[int] = set()
        self.member_share: list[float] = []
        self.member_s = 0.0  # simulated seconds of swarm ticks, weighted by the members' share
        self.swarm_s = 0.0  # simulated seconds of swarm ticks
        self._last_t: float | None = None
        self.snaps = 0
        self.enabled = True

    def __call__(self, snap: LoopSnapshot, _out: object) -> None:
        if not self.enabled:
            return
        self.snaps += 1
        f = snap.fleet
        keep = np.array([int(s) not in self.ignore for s in f.sysid], dtype=bool)
        pos = f.pos_ned[keep]
        ok = np.isfinite(pos).all(axis=1) & f.link_ok[keep]
        p = pos[ok]
        m = closest_pair_m(p)
        self.min_sep = min(self.min_sep, m)
        self.breaches += m < self.env.min_separation_m
        carried = dead_reckon(pos, f.vel_ned[keep], f.position_age_s()[keep], self.max_report_age_s)[ok]
        self.view_dr_min_sep = min(self.view_dr_min_sep, closest_pair_m(carried))
        if self.tap is not None:
            self._true_separation(f, keep & ok, snap.t_s)
        if self.env.has_geofence:
            lo, hi = self.env.geofence_min_ned, self.env.geofence_max_ned
            out = ((p < lo) | (p > hi)).any(axis=1)
            ids = f.sysid[keep][ok]
            self.outside.update(int(s) for s in ids[out])
        # each tick stands for the simulated time since the one before (a late tick for longer)
        dt = 0.0 if self._last_t is None else max(0.0, snap.t_s - self._last_t)
        self._last_t = snap.t_s
        if snap.swarm_running:
            in_set = keep & (snap.members | np.isin(f.sysid, snap.left))
            if in_set.any():
                share = float(snap.members[in_set].mean())
                self.member_share.append(share)
                self.member_s += share * dt
                self.swarm_s += dt

    def _true_separation(self, f: object, sel: np.ndarray, t_s: float) -> None:
        rows = []
        for k in np.flatnonzero(sel):
            got = self.tap.latest.get(int(f.sysid[k]))  # type: ignore[union-attr, attr-defined]
            if got is None:
                continue
            t_got, local, vel = got
            offset = f.pos_ned[k] - f.pos_local_ned[k]  # type: ignore[attr-defined]
            rows.append(np.asarray(local) + np.asarray(vel) * max(0.0, t_s - t_got) + offset)
        m = closest_pair_m(np.array(rows).reshape(-1, 3))
        self.true_min_sep = min(self.true_min_sep, m)
        self.true_breaches += m < self.env.min_separation_m

    def member_time_share(self) -> float | None:
        """The members' share of the swarm's simulated flying time (1: everyone, all along)."""
        return self.member_s / self.swarm_s if self.swarm_s > 0 else None


def recorder_for(gcs: Gcs, ignore: set[int] | None = None, *, tap: PositionTapFactory | None = None) -> Recorder:
    """A fault's recorder: the chaos environment, reports carried as far as this GCS's safety
    layer carries them."""
    return Recorder(chaos_environment(), ignore, tap=tap, max_report_age_s=gcs.loop.config.safety.max_report_age_s)


async def settle(gcs: Gcs, timeout_s: float = 3.0) -> None:
    """Give every vehicle up to ``timeout_s`` (simulated) to be heard again and, if it is in
    OFFBOARD, to be back in the swarm: under heavy loss a vehicle may read as lost for a moment,
    and it rejoins at the loop's next tick after it is heard (membership also wants it streaming).
    "unaccounted" means it was not heard again; "not_safe" that it was heard but never rejoined."""
    lost_after = gcs.link.config.lost_after_s
    for s in (int(x) for x in gcs.fleet().sysid):
        await gcs.link.wait_for_state(s, lambda r: gcs.clock.now() - r.last_heartbeat_s < lost_after, timeout_s)
    heard_s = gcs.clock.now()

    async def rejoined() -> None:
        async for snap in gcs.snapshots():
            f = snap.fleet
            if snap.t_s > heard_s and not np.any(f.link_ok & f.in_offboard & ~snap.members):
                return
    if gcs.snapshot() is None:
        return  # no swarm running: nothing to rejoin
    try:
        await clock_timeout(gcs.clock, rejoined(), timeout_s)
    except TimeoutError:
        pass  # classify says which vehicle did not rejoin


def classify(gcs: Gcs, ignore: set[int] | None = None) -> dict[str, list[int]]:
    """Each vehicle's state at the loop's last tick (the fleet and the swarm's members of one
    snapshot; the fleet now when no swarm runs): flying (with the swarm), safe, unaccounted or
    not_safe."""
    ignore = ignore or set()
    snap = gcs.snapshot()
    f = snap.fleet if snap is not None else gcs.fleet()
    members = set()
    if snap is not None:
        members = {int(s) for s, m in zip(snap.fleet.sysid, snap.members, strict=True) if m}
    out: dict[str, list[int]] = {"flying": [], "safe": [], "unaccounted": [], "not_safe": []}
    for k, s in enumerate(int(x) for x in f.sysid):
        if s in ignore:
            continue
        if not f.link_ok[k]:
            out["unaccounted"].append(s)
        elif f.in_offboard[k] and s in members:
            out["flying"].append(s)
        elif int(f.custom_mode[k]) in SAFE_MODES or (not f.armed[k] and f.landed_state[k] in
                                                       (MavLandedState.ON_GROUND, MavLandedState.UNDEFINED)):
            out["safe"].append(s)
        else:
            out["not_safe"].append(s)
    return out


def fill_outcome(o: FaultOutcome, rec: Recorder, state: dict[str, list[int]]) -> None:
    o.unaccounted = len(state["unaccounted"])
    o.not_safe = len(state["not_safe"])
    o.separation_breaches = rec.breaches
    o.min_separation_m = rec.min_sep
    o.geofence_exits = len(rec.outside)
    share = rec.member_time_share()
    o.extra["member_share"] = round(share, 3) if share is not None else None
    o.extra["view_dr_min_sep_m"] = round(rec.view_dr_min_sep, 2)
    if rec.tap is not None:
        o.extra["true_sep_breaches"] = rec.true_breaches
        o.extra["true_min_sep_m"] = round(rec.true_min_sep, 2)
