"""The α trade-off (issue 12): sweep points grouped by their settings, seeds pooled.

``tradeoff_rows(records, swept_keys)`` turns a sweep's point records into one row per setting
(every swept key but ``run.seed``): how many seeds ran, the traverse rate and its standard
error, the mean traverse time of the seeds that traversed, and mean and s.d. over seeds of
``autonomy_share_during``, ``m_group_during`` and ``nn_ks_during``. A scenario without a wall
has ``traversed = None`` in every point: its rate stays None (empty in the CSV), never 0.
A setting without influenced ticks (α = 0, or an operator that never engaged) keeps all its
autonomy by definition (nothing is taken): 1, and the row says so in ``autonomy_by_definition``;
its ``m_group_during`` is then the settled run's (``m_group_before``), the state left alone.
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["TRADEOFF_COLUMNS", "tradeoff_rows", "write_tradeoff_csv"]

SPREAD_METRICS = ("autonomy_share_during", "m_group_during", "nn_ks_during", "m_group_before")
TRADEOFF_COLUMNS = ("n_seeds", "n_with_wall", "traverse_rate", "traverse_rate_se", "traverse_time_s_mean",
                    *(f"{m}_{s}" for m in SPREAD_METRICS for s in ("mean", "sd")), "autonomy_by_definition",
                    "wall_breaches_total", "n_groups_max")


def _numbers(values: Sequence[Any]) -> list[float]:
    return [float(v) for v in values if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)]


def _mean_sd(values: Sequence[Any]) -> tuple[float | None, float | None]:
    xs = _numbers(values)
    if not xs:
        return None, None
    mean = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0
    return mean, sd


def tradeoff_rows(records: Sequence[Mapping[str, Any]], swept_keys: Sequence[str]) -> list[dict[str, Any]]:
    """One row per setting of the swept keys other than ``run.seed`` (in first-seen order)."""
    group_keys = [k for k in swept_keys if k != "run.seed"]
    groups: dict[str, list[Mapping[str, Any]]] = {}
    settings: dict[str, dict[str, Any]] = {}
    for r in records:
        if r.get("status") != "ok":
            continue
        setting = {k: r["params"].get(k) for k in group_keys}
        key = json.dumps(setting, sort_keys=True, default=str)
        groups.setdefault(key, []).append(r["metrics"])
        settings[key] = setting
    rows = []
    for key, ms in groups.items():
        row: dict[str, Any] = dict(settings[key])
        walled = [m["traversed"] for m in ms if m.get("traversed") is not None]
        row["n_seeds"], row["n_with_wall"] = len(ms), len(walled)
        if walled:
            rate = sum(bool(t) for t in walled) / len(walled)
            row["traverse_rate"] = rate
            row["traverse_rate_se"] = math.sqrt(rate * (1 - rate) / len(walled))
            row["traverse_time_s_mean"] = _mean_sd([m.get("traverse_time_s") for m in ms if m.get("traversed")])[0]
            row["wall_breaches_total"] = int(sum(_numbers([m.get("agents_breached_wall") for m in ms])))
        else:
            row.update(traverse_rate=None, traverse_rate_se=None, traverse_time_s_mean=None, wall_breaches_total=None)
        for metric in SPREAD_METRICS:
            row[f"{metric}_mean"], row[f"{metric}_sd"] = _mean_sd([m.get(metric) for m in ms])
        no_influence = all(m.get("autonomy_share_during") is None for m in ms)
        row["autonomy_by_definition"] = no_influence
        if no_influence:  # nothing taken; the swarm's own state is its settled run ("before")
            row["autonomy_share_during_mean"], row["autonomy_share_during_sd"] = 1.0, 0.0
            row["m_group_during_mean"], row["m_group_during_sd"] = row["m_group_before_mean"], row["m_group_before_sd"]
        groups_max = _numbers([m.get("n_groups_max") for m in ms])
        row["n_groups_max"] = int(max(groups_max)) if groups_max else None
        rows.append(row)
    return rows


def write_tradeoff_csv(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    keys = [k for k in (rows[0] if rows else {}) if k not in TRADEOFF_COLUMNS]
    tmp = path.with_suffix(".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow([*keys, *TRADEOFF_COLUMNS])
        for row in rows:
            writer.writerow([("" if row.get(k) is None else row.get(k)) for k in (*keys, *TRADEOFF_COLUMNS)])
    os.replace(tmp, path)
