"""Pure view model: what the panels show, computed from a ``LoopSnapshot`` (no Textual here).

Severity thresholds are module constants so docs/console.md and the tests name the same numbers.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from gcs.loop import LoopSnapshot
from gcs.types import Environment

from px4_contract.mavlink_enums import MavLandedState as LandedState

__all__ = ["COLUMNS", "Cell", "FleetRow", "History", "SafetyCounter", "Severity", "SwarmSummary", "fleet_rows",
           "nearest_neighbour_m", "swarm_summary", "unsafe_agents"]


class Severity(enum.IntEnum):
    OK = 0
    WARN = 1
    ERROR = 2
    FATAL = 3


# thresholds: (warn at or above, error at or above)
HEARTBEAT_AGE_S = (0.6, 1.5)  # 1.5 s is the link's lost_after_s default
LOSS_PCT = (5.0, 20.0)
SETPOINT_AGE_S = (0.3, 0.5)  # half of PX4's default COM_OF_LOSS_T (1 s), after which it leaves OFFBOARD
BATTERY_PCT = (30.0, 15.0)  # warn below, error below; fatal below BATTERY_FATAL_PCT
BATTERY_FATAL_PCT = 5.0

COLUMNS: tuple[tuple[str, str], ...] = (
    ("sysid", "id"), ("mode", "mode"), ("armed", "arm"), ("landed", "land"), ("hb", "hb s"), ("loss", "loss%"),
    ("sp", "sp s"), ("batt", "bat%"), ("alt", "alt m"), ("speed", "m/s"), ("nn", "nn m"),
)

_LANDED_SHORT = {LandedState.UNDEFINED: "?", LandedState.ON_GROUND: "gnd", LandedState.IN_AIR: "air",
                 LandedState.TAKEOFF: "t/o", LandedState.LANDING: "lnd"}


@dataclass(frozen=True, slots=True)
class Cell:
    text: str
    severity: Severity = Severity.OK


@dataclass(frozen=True, slots=True)
class FleetRow:
    sysid: int
    cells: tuple[Cell, ...]  # in COLUMNS order

    @property
    def severity(self) -> Severity:
        return max(c.severity for c in self.cells)


def _above(value: float, warn: float, error: float) -> Severity:
    if not math.isfinite(value):
        return Severity.ERROR
    return Severity.ERROR if value >= error else Severity.WARN if value >= warn else Severity.OK


def nearest_neighbour_m(pos_ned: np.ndarray, present: np.ndarray) -> np.ndarray:
    """(N,) distance to the nearest other present vehicle (inf when alone or absent). All pairs:
    the console shows at most a few hundred vehicles."""
    pos = np.asarray(pos_ned, dtype=float)
    ok = np.asarray(present, dtype=bool) & np.isfinite(pos).all(axis=1)
    out = np.full(len(pos), np.inf)
    idx = np.flatnonzero(ok)
    if len(idx) > 1:
        p = pos[idx]
        d = np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)
        np.fill_diagonal(d, np.inf)
        out[idx] = d.min(axis=1)
    return out


def _fmt(value: float, spec: str, missing: str = "-") -> str:
    return format(value, spec) if math.isfinite(value) else missing


def fleet_rows(snap: LoopSnapshot, environment: Environment) -> list[FleetRow]:
    f = snap.fleet
    present = f.aligned & ~f.duplicate & f.link_ok
    nn = nearest_neighbour_m(f.pos_ned, present)
    sep = environment.min_separation_m
    rows = []
    for k in range(f.n):
        sysid = int(f.sysid[k])
        armed = bool(f.armed[k])
        landed = LandedState(int(f.landed_state[k])) if int(f.landed_state[k]) in LandedState._value2member_map_ \
            else LandedState.UNDEFINED
        airborne = armed and landed != LandedState.ON_GROUND
        hb_age = float(f.t_s - f.last_heartbeat_s[k])
        lost = not bool(f.link_ok[k])
        hb_sev = Severity.FATAL if (lost and airborne) else _above(hb_age, *HEARTBEAT_AGE_S)
        if lost:
            hb_sev = max(hb_sev, Severity.ERROR)
        mode = f.mode_name(k)
        in_set = sysid in snap.left or bool(snap.members[k])
        mode_sev = Severity.WARN if (in_set and not bool(f.in_offboard[k])) else Severity.OK
        if f.duplicate[k]:
            mode, mode_sev = "DUPLICATE", Severity.ERROR
        loss = float(f.packet_loss[k]) * 100.0
        sp_age = float(f.setpoint_age_s[k])
        sp_sev = _above(sp_age, *SETPOINT_AGE_S) if bool(f.streaming[k]) else Severity.OK
        batt = float(f.battery_remaining_pct[k])
        if not math.isfinite(batt):
            batt_sev = Severity.OK
        elif batt < BATTERY_FATAL_PCT:
            batt_sev = Severity.FATAL
        else:
            batt_sev = Severity.ERROR if batt < BATTERY_PCT[1] else Severity.WARN if batt < BATTERY_PCT[0] else Severity.OK
        alt = -float(f.pos_ned[k, 2])
        speed = float(np.linalg.norm(f.vel_ned[k])) if np.isfinite(f.vel_ned[k]).all() else math.nan
        d = float(nn[k])
        nn_sev = Severity.OK
        if math.isfinite(d) and airborne:
            nn_sev = Severity.ERROR if d < sep else Severity.WARN if d < 2 * sep else Severity.OK
        cells = (
            Cell(f"{sysid}", Severity.OK),
            Cell("LOST" if lost else mode.removeprefix("AUTO_")[:9], Severity.ERROR if lost else mode_sev),
            Cell("yes" if armed else "no"),
            Cell(_LANDED_SHORT[landed]),
            Cell(_fmt(hb_age, ".1f", "never") if hb_age < 1e6 else "never", hb_sev),
            Cell(f"{loss:.0f}", _above(loss, *LOSS_PCT)),
            Cell(_fmt(sp_age, ".2f") if bool(f.streaming[k]) else "-", sp_sev),
            Cell(_fmt(batt, ".0f"), batt_sev),
            Cell(_fmt(alt, ".1f")),
            Cell(_fmt(speed, ".1f")),
            Cell(_fmt(d, ".1f"), nn_sev),
        )
        rows.append(FleetRow(sysid, cells))
    return rows


def unsafe_agents(snap: LoopSnapshot, environment: Environment) -> np.ndarray:
    """(N,) bool: airborne vehicles closer than the minimum separation to another, inside a
    wall, or outside the geofence (what the loop counts as safety events)."""
    f = snap.fleet
    present = f.aligned & ~f.duplicate & f.link_ok & f.armed
    pos = np.nan_to_num(np.asarray(f.pos_ned, dtype=float), nan=np.inf)
    bad = nearest_neighbour_m(f.pos_ned, present) < environment.min_separation_m
    finite = np.isfinite(pos).all(axis=1)
    for wall in environment.walls:
        bad |= finite & wall.contains(np.where(finite[:, None], pos, 0.0))
    if environment.has_geofence:
        lo, hi = environment.geofence_min_ned, environment.geofence_max_ned
        bad |= finite & ((pos < lo) | (pos > hi)).any(axis=1)
    return bad & present


class SafetyCounter:
    """Counts safety events: a vehicle becoming unsafe (rising edge) is one event."""

    def __init__(self) -> None:
        self.count = 0
        self._unsafe: set[int] = set()

    def update(self, snap: LoopSnapshot, environment: Environment) -> int:
        now = {int(s) for s, u in zip(snap.fleet.sysid, unsafe_agents(snap, environment), strict=True) if u}
        self.count += len(now - self._unsafe)
        self._unsafe = now
        return len(now)


@dataclass(frozen=True, slots=True)
class SwarmSummary:
    t_s: float
    tick: int
    n_vehicles: int
    n_offboard: int
    n_members: int
    p_group: float
    m_group: float
    centroid_ned: tuple[float, float, float]
    min_separation_m: float
    mean_u: float  # mean |alpha * u_i| over members
    autonomy_share: float = math.nan  # mean |d_i| / (|d_i| + |alpha u_i|) over members (LoopSnapshot)
    # the science's live autonomy and bound figures (issue 18; gcs.loop.aids.live_figures), each
    # (label, value or None); empty while the snapshot has none of them
    live: tuple[tuple[str, float | None], ...] = ()


# LoopSnapshot fields the swarm panel shows when the loop provides them (label, field name)
LIVE_FIELDS = (("turn agree", "turn_agreement"), ("intrusion", "intrusion_median"),
               ("bound binds", "bound_bind_fraction"))


def swarm_summary(snap: LoopSnapshot) -> SwarmSummary:
    f = snap.fleet
    present = f.aligned & ~f.duplicate & f.link_ok & np.isfinite(f.pos_ned).all(axis=1)
    centroid = tuple(float(x) for x in f.pos_ned[present].mean(axis=0)) if present.any() else (math.nan,) * 3
    members = np.asarray(snap.members, dtype=bool)
    mean_u = float(np.linalg.norm(snap.u_ned[members], axis=1).mean() * snap.tuning.alpha) if members.any() else 0.0
    return SwarmSummary(snap.t_s, snap.tick, f.n, int(f.in_offboard.sum()), int(members.sum()),
                        float(snap.polarisation), float(snap.milling), centroid,  # type: ignore[arg-type]
                        float(snap.min_separation_m), mean_u, float(snap.autonomy_share),
                        _live(snap))


def _live(snap: LoopSnapshot) -> tuple[tuple[str, float | None], ...]:
    """The science's figures the snapshot carries ((label, value) for each, None where that one is
    missing), or () when it carries none: the panel then shows the autonomy figures."""
    values = tuple((label, _optional(getattr(snap, name, None))) for label, name in LIVE_FIELDS)
    return values if any(v is not None for _, v in values) else ()


def _optional(value: object) -> float | None:
    try:
        return None if value is None else float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None


class History:
    """The last ``window_s`` of a few named series on the loop's clock, bounded."""

    def __init__(self, window_s: float = 60.0, maxlen: int = 2000) -> None:
        self.window_s = window_s
        self._series: dict[str, deque[tuple[float, float]]] = {}
        self._maxlen = maxlen

    def add(self, t_s: float, **values: float) -> None:
        for name, v in values.items():
            q = self._series.setdefault(name, deque(maxlen=self._maxlen))
            if q and t_s <= q[-1][0]:
                continue
            q.append((t_s, float(v)))
            while q and q[0][0] < t_s - self.window_s:
                q.popleft()

    def values(self, name: str) -> list[float]:
        return [v if math.isfinite(v) else 0.0 for _, v in self._series.get(name, ())]
