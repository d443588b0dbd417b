"""Microscopic retention against the alpha = 0 twin: what the operator changed in the agents'
interactions, measured against the same seed flown without influence.

The twin is the same scenario, the same seed, with alpha = 0 (``scenarios.twin`` runs or
caches it). Both runs draw the same random numbers, so they are identical until the operator
first engages; from then on the twin shows what the swarm does alone in the same ticks.
Every figure compares the guided run's *window* (its influenced ticks) with the twin's same
ticks, and the noise level of each comparison is measured on the twin alone: the statistic
between pairs of disjoint, equally long windows of the twin's settled part (its 95th
percentile is the *null*: a difference the swarm shows against itself one window in twenty).

Pure functions of the recorders' arrays (``RunArrays``); docs/maths.md, "Retention".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from gcs.loop.metrics import TIMESERIES_COLUMNS, MetricsRecorder, ks_statistic, settle_index

__all__ = ["CLOSE_ENCOUNTER_M", "NULL_PAIRS_MAX", "RunArrays", "circular_stats", "load_arrays", "null_quantile",
           "retention", "retention_verdict", "run_arrays", "save_arrays"]

CLOSE_ENCOUNTER_M = 0.5  # two agents closer than this: a close encounter (the safety separation)
NULL_PAIRS_MAX = 200  # pairs of twin windows the null is drawn from (evenly spread)
NULL_QUANTILE = 0.95


@dataclass(frozen=True, eq=False)
class RunArrays:
    """One run's per-tick series, as the twin comparison needs them (rows: ticks)."""

    t_s: np.ndarray  # (T,)
    influenced: np.ndarray  # (T,) bool: alpha > 0 and a hand contributes
    engaged: np.ndarray  # (T,) bool: a hand contributes (whatever alpha is)
    settled: int  # first tick of the settled, autonomous part (the spawn transient excluded)
    agent_nn_m: np.ndarray  # (T, N) float32: each agent's nearest neighbour (NaN: inactive or unmeasured)
    zones: np.ndarray  # (T, N, 3) int16: n_r, n_o, n_a (-1: unknown)
    local_order: np.ndarray  # (T,)
    bank_mean_deg: np.ndarray  # (T,) swarm-mean bank a multirotor needs for its turn (kinematic proxy)
    roll_mean_deg: np.ndarray  # (T,) ATTITUDE roll, swarm mean (NaN on the kinematic backend)
    pitch_mean_deg: np.ndarray  # (T,)
    yaw_deg: np.ndarray  # (T, N) float32: each agent's yaw (NaN: inactive)
    p_group: np.ndarray  # (T,)
    m_group: np.ndarray  # (T,)


def run_arrays(recorder: MetricsRecorder, yaw_deg: np.ndarray | None = None) -> RunArrays:
    """The ``RunArrays`` of a finished recording (per-agent arrays need N <= RETENTION_AGENTS_MAX;
    larger runs get empty ones)."""
    ts = recorder.timeseries()
    col = {name: ts[:, i] for i, name in enumerate(TIMESERIES_COLUMNS)}
    n_t, n = len(ts), recorder.n_agents
    nn = np.full((n_t, n), np.nan, dtype=np.float32)
    zones = np.full((n_t, n, 3), -1, dtype=np.int16)
    for tick, row in recorder.agent_nn.items():
        nn[tick] = row
    for tick, row in recorder.agent_zones.items():
        if tick < n_t:
            zones[tick] = row
    engaged = (col["left_engaged"] > 0) | (col["right_engaged"] > 0)
    influenced = col["influenced"] > 0
    first = int(np.flatnonzero(engaged)[0]) if engaged.any() else n_t
    settled = settle_index(col["t"][:first], col["p_group"][:first], col["m_group"][:first], recorder.settle_min_s)
    if yaw_deg is None:
        yaw_deg = recorder.agent_yaw_deg()
    return RunArrays(col["t"], influenced, engaged, first // 2 if settled is None else settled, nn, zones,
                     col["local_order"], col["bank_mean_deg"], col["roll_mean_deg"], col["pitch_mean_deg"],
                     yaw_deg, col["p_group"], col["m_group"])


def save_arrays(path: Path, arrays: RunArrays) -> None:
    np.savez_compressed(path, **{f.name: np.asarray(getattr(arrays, f.name)) for f in fields(RunArrays)})


def load_arrays(path: Path) -> RunArrays:
    with np.load(path) as z:
        values = {f.name: z[f.name] for f in fields(RunArrays)}
    values["settled"] = int(values["settled"])
    return RunArrays(**values)


@dataclass(frozen=True, eq=False)
class _Aligned(RunArrays):
    matched: np.ndarray = None  # type: ignore[assignment]  # (T,) bool: the twin has a tick within half a step


def align(twin: RunArrays, t_s: np.ndarray) -> _Aligned:
    """The twin's rows at the guided run's tick times ``t_s``: its nearest tick, where one is
    within half a step (the kinematic backend's ticks coincide; the sitl backend's can be one
    tick apart where the two flights started their recorders differently). ``settled`` is
    carried over as a time."""
    tt = np.asarray(twin.t_s, dtype=float)
    t = np.asarray(t_s, dtype=float)
    if len(tt) == 0:
        raise ValueError("retention: the twin has no ticks")
    dt = float(np.median(np.diff(tt))) if len(tt) > 1 else 1.0
    k = np.clip(np.searchsorted(tt, t), 1, len(tt) - 1) if len(tt) > 1 else np.zeros(len(t), dtype=int)
    if len(tt) > 1:
        k = np.where(np.abs(tt[k - 1] - t) <= np.abs(tt[k] - t), k - 1, k)
    matched = np.abs(tt[k] - t) <= dt / 2 + 1e-9
    if len(tt) == len(t) and np.array_equal(tt, t):
        k = np.arange(len(t))
        matched = np.ones(len(t), dtype=bool)
    values = {f.name: np.asarray(getattr(twin, f.name))[k] for f in fields(RunArrays) if f.name != "settled"}
    values["t_s"] = t
    settled_t = tt[min(twin.settled, len(tt) - 1)]
    values["settled"] = int(np.searchsorted(t, settled_t))
    return _Aligned(**values, matched=matched)


# -- statistics ---------------------------------------------------------------------------------
def _pooled(a: np.ndarray, mask: np.ndarray) -> np.ndarray:
    v = a[mask].ravel()
    return v[np.isfinite(v)].astype(float)


def _ks(a: np.ndarray, b: np.ndarray) -> float | None:
    return ks_statistic(a, b) if a.size and b.size else None


def _zone_ks(za: np.ndarray, zb: np.ndarray) -> float | None:
    """Max over the three zones of the KS distance between the per-agent-tick neighbour counts."""
    out = []
    for z in range(3):
        a = za[..., z].ravel()
        b = zb[..., z].ravel()
        a, b = a[a >= 0], b[b >= 0]
        if a.size and b.size:
            out.append(ks_statistic(a.astype(float), b.astype(float)))
    return max(out) if out else None


def _windows(n_ticks: int, start: int, length: int) -> list[tuple[int, int]]:
    """Pairs of disjoint windows [a, a + length), [b, b + length) inside [start, n_ticks),
    starts on a grid of length/4, at most NULL_PAIRS_MAX pairs evenly spread."""
    step = max(1, length // 4)
    starts = list(range(start, n_ticks - length + 1, step))
    pairs = [(a, b) for i, a in enumerate(starts) for b in starts[i + 1:] if b >= a + length]
    if len(pairs) > NULL_PAIRS_MAX:
        pick = np.linspace(0, len(pairs) - 1, NULL_PAIRS_MAX).round().astype(int)
        pairs = [pairs[k] for k in pick]
    return pairs


def null_quantile(twin: RunArrays, length: int, stat, q: float = NULL_QUANTILE) -> tuple[float | None, float]:
    """(the q-quantile of ``stat(mask_a, mask_b)`` over pairs of disjoint twin windows of
    ``length`` ticks in its settled part, the window length in seconds actually used). When
    the settled part cannot hold two such windows, the longest that fit twice are used."""
    n_t = len(twin.t_s)
    room = n_t - twin.settled
    length = max(1, min(length, room // 2))
    pairs = _windows(n_t, twin.settled, length)
    values = []
    for a, b in pairs:
        ma = np.zeros(n_t, dtype=bool)
        mb = np.zeros(n_t, dtype=bool)
        ma[a:a + length] = True
        mb[b:b + length] = True
        v = stat(ma, mb)
        if v is not None:
            values.append(v)
    dt = float(np.median(np.diff(twin.t_s))) if n_t > 1 else 0.0
    return (float(np.quantile(values, q)) if values else None), length * dt


def _encounters_per_agent_min(nn: np.ndarray, mask: np.ndarray, t_s: np.ndarray) -> float | None:
    """Onsets of a nearest neighbour closer than CLOSE_ENCOUNTER_M per agent and minute over
    the ticks of ``mask`` (an onset: closer now, not at the previous tick of the window)."""
    rows = nn[mask]
    if rows.shape[0] < 2 or rows.shape[1] == 0:
        return None
    close = rows < CLOSE_ENCOUNTER_M
    known = np.isfinite(rows)
    onsets = int((close[1:] & ~close[:-1] & known[:-1]).sum())
    dt = float(np.median(np.diff(t_s))) if len(t_s) > 1 else 0.0
    agent_minutes = known.sum() * dt / 60.0
    return onsets / agent_minutes if agent_minutes > 0 else None


def circular_stats(yaw_deg: np.ndarray, mask: np.ndarray) -> dict[str, float | None]:
    """Over the agent-ticks of ``mask``: the circular mean of yaw (deg), the resultant length
    of the agent-tick headings (1: one heading; 0: all round), and the arithmetic mean of yaw
    wrapped into (-180, 180] (the paper's Fig. 7 reading, which a mill's headings spread all
    round put near 0)."""
    v = yaw_deg[mask].ravel().astype(float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"circular_mean_deg": None, "resultant": None, "arithmetic_mean_deg": None}
    r = np.radians(v)
    c, s = np.cos(r).mean(), np.sin(r).mean()
    wrapped = np.degrees(np.arctan2(np.sin(r), np.cos(r)))
    wrapped[wrapped <= -180.0] += 360.0
    return {"circular_mean_deg": float(np.degrees(math.atan2(s, c))), "resultant": float(math.hypot(c, s)),
            "arithmetic_mean_deg": float(wrapped.mean())}


def retention(guided: RunArrays, twin: RunArrays, window: np.ndarray | None = None) -> dict[str, Any]:
    """The guided run's window (default: its influenced ticks) against the twin's same ticks:
    nearest-neighbour KS and its null, median NN ratio, local alignment change, zone-occupancy
    KS and its null, close encounters per agent-minute (both runs), the bank (kinematic roll
    stand-in) KS and, with ATTITUDE, roll and pitch KS and mean changes; and yaw statistics of
    both. Raises ValueError when the runs do not line up tick for tick."""
    twin = align(twin, guided.t_s)
    w = guided.influenced.copy() if window is None else np.asarray(window, dtype=bool)
    w &= twin.matched
    n_w = int(w.sum())
    out: dict[str, Any] = {"retention_window_ticks": n_w,
                           "retention_window_s": float(n_w * np.median(np.diff(guided.t_s))) if n_w else 0.0}
    if n_w < 2:
        return out
    nn_g, nn_t = _pooled(guided.agent_nn_m, w), _pooled(twin.agent_nn_m, w)
    out["nn_ks_during"] = _ks(nn_g, nn_t)
    out["nn_ks_null_q95"], out["null_window_s"] = null_quantile(
        twin, n_w, lambda a, b: _ks(_pooled(twin.agent_nn_m, a), _pooled(twin.agent_nn_m, b)))
    fin_g, fin_t = nn_g[np.isfinite(nn_g)], nn_t[np.isfinite(nn_t)]
    out["nn_median_m"] = float(np.median(fin_g)) if fin_g.size else None
    out["nn_median_m_twin"] = float(np.median(fin_t)) if fin_t.size else None
    out["nn_median_ratio"] = (out["nn_median_m"] / out["nn_median_m_twin"]
                              if out["nn_median_m"] is not None and out["nn_median_m_twin"] else None)
    lo_g, lo_t = _pooled(guided.local_order, w), _pooled(twin.local_order, w)
    out["local_order"] = float(lo_g.mean()) if lo_g.size else None
    out["local_order_twin"] = float(lo_t.mean()) if lo_t.size else None
    out["local_order_change"] = (out["local_order"] - out["local_order_twin"]
                                 if lo_g.size and lo_t.size else None)
    out["zone_ks_during"] = _zone_ks(guided.zones[w], twin.zones[w])
    out["zone_ks_null_q95"], _ = null_quantile(twin, n_w, lambda a, b: _zone_ks(twin.zones[a], twin.zones[b]))
    out["close_per_agent_min"] = _encounters_per_agent_min(guided.agent_nn_m, w, guided.t_s)
    out["close_per_agent_min_twin"] = _encounters_per_agent_min(twin.agent_nn_m, w, twin.t_s)
    bank_g, bank_t = _pooled(guided.bank_mean_deg, w), _pooled(twin.bank_mean_deg, w)
    out["bank_ks_during"] = _ks(bank_g, bank_t)
    out["bank_mean_deg"] = float(bank_g.mean()) if bank_g.size else None
    out["bank_mean_deg_twin"] = float(bank_t.mean()) if bank_t.size else None
    out["bank_abs_mean_deg"] = float(np.abs(bank_g).mean()) if bank_g.size else None
    out["bank_abs_mean_deg_twin"] = float(np.abs(bank_t).mean()) if bank_t.size else None
    for axis in ("roll", "pitch"):
        a = _pooled(getattr(guided, f"{axis}_mean_deg"), w)
        b = _pooled(getattr(twin, f"{axis}_mean_deg"), w)
        out[f"{axis}_ks_during"] = _ks(a, b)
        out[f"{axis}_mean_delta_deg"] = float(a.mean() - b.mean()) if a.size and b.size else None
    for tag, run in (("", guided), ("_twin", twin)):
        for k, v in circular_stats(run.yaw_deg, w).items():
            out[f"yaw_{k}{tag}"] = v
    return out


# -- the verdict (issue 18's criteria for "agent-agent interactions not significantly altered") --
NN_KS_SLACK = 0.10  # the guided window's NN KS may exceed the twin's own q95 by this much
NN_MEDIAN_TOLERANCE = 0.20  # median NN distance within +-20 % of the twin's
LOCAL_ORDER_TOLERANCE = 0.05  # local alignment within +-0.05 of the twin's
CLOSE_RATE_FACTOR = 1.5  # close encounters at most 1.5x the twin's rate


def retention_verdict(ret: dict[str, Any]) -> list[tuple[str, str, bool | None]]:
    """(criterion, measured, met) for each retention criterion; met is None when the figure
    could not be measured (no window, no twin)."""
    def f(x: Any, fmt: str = ".2f") -> str:
        return "—" if x is None else format(x, fmt)

    rows: list[tuple[str, str, bool | None]] = []
    ks, null = ret.get("nn_ks_during"), ret.get("nn_ks_null_q95")
    rows.append((f"NN-distance KS ≤ twin's null q95 + {NN_KS_SLACK:g}", f"{f(ks)} vs {f(null)} + {NN_KS_SLACK:g}",
                 None if ks is None or null is None else ks <= null + NN_KS_SLACK))
    ratio = ret.get("nn_median_ratio")
    rows.append((f"median NN within ±{NN_MEDIAN_TOLERANCE:.0%} of the twin's", f(ratio, ".2f") + "×",
                 None if ratio is None else abs(ratio - 1.0) <= NN_MEDIAN_TOLERANCE))
    lo = ret.get("local_order_change")
    rows.append((f"local alignment within ±{LOCAL_ORDER_TOLERANCE:g}", f(lo, "+.3f"),
                 None if lo is None else abs(lo) <= LOCAL_ORDER_TOLERANCE))
    c, c0 = ret.get("close_per_agent_min"), ret.get("close_per_agent_min_twin")
    rows.append((f"close encounters (< 0.5 m) ≤ {CLOSE_RATE_FACTOR:g}× the twin's", f"{f(c, '.3f')} vs {f(c0, '.3f')} per agent-min",
                 None if c is None or c0 is None else c <= CLOSE_RATE_FACTOR * c0 + 1e-12))
    return rows
