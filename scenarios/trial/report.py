"""``swarmgcs trial report DIR... --out DIR``: every trial found under the given directories as
one CSV row, a summary per subject and operator, and a figure, with the scripted baseline.

Per trial (``trials.csv``): subject, operator, trial, seed, practice, backend; the task —
``traversed`` (task success), ``traverse_time_s``, wall contacts (``wall_contact_agent_steps``
when the run reports it, else ``agents_breached_wall``); retention figures as the run reports them
(``RETENTION_KEYS``, empty when a run has none); the operator's effort, from the trial's own
recording and tick log (``effort``): the engaged duty cycle (share of samples with a hand
contributing), the hand path length (how far the planes moved *relative to the swarm's centroid*,
both hands, metres) and the mean |α·ū| (the mean push over the ticks a hand contributed); and the
NASA-TLX scales with their unweighted mean (raw TLX) when ``tlx.json`` is there.

The baseline: for each scenario and seed among the trials, the scripted operator ``shepherd``
(the science's; ``canyon`` while ``shepherd`` does not exist) flies the same run headless, as
subject ``baseline`` (kept in ``OUT/baseline/`` and reused when there).

``summary.csv`` is one row per subject and operator (practice runs left out): trials, success
rate, median traverse time of the successful trials, wall contacts, and the effort means;
``summary.png`` draws them (the ``[plots]`` extra; without it the figure is skipped with a note).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RETENTION_KEYS", "baseline_kind", "collect_trials", "effort", "write_report"]

RETENTION_KEYS = ("largest_group_share", "nn_ks_during", "nn_ks_null_q95", "local_order_during", "n_groups_max",
                  "turn_agreement", "intrusion_median", "bound_bind_fraction")
TLX_COLUMNS = ("tlx_mental", "tlx_physical", "tlx_temporal", "tlx_performance", "tlx_effort", "tlx_frustration")
COLUMNS = ("subject", "operator", "trial", "seed", "practice", "backend", "traversed", "traverse_time_s",
           "wall_contacts", *RETENTION_KEYS, "duty_cycle", "hand_path_m", "mean_push", *TLX_COLUMNS, "tlx_raw")


def baseline_kind() -> str:
    from vr_input.base import OPERATOR_KINDS

    return "shepherd" if "shepherd" in OPERATOR_KINDS else "canyon"


def _centroids(ticks: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_s, centroid (T,3), mean push |α·ū| (T,)) from either tick-log form: the kinematic run's
    rows (centroid_n/e/d, u_n/e/d, alpha) or the console loop's (pos_ned, member, u_ned, tuning)."""
    t, c, push = [], [], []
    for row in ticks:
        if "centroid_n" in row:
            t.append(row["t"])
            c.append([row["centroid_n"], row["centroid_e"], row["centroid_d"]])
            u = np.array([row["u_n"], row["u_e"], row["u_d"]], dtype=float)
            push.append(float(np.linalg.norm(u)) * float(row["alpha"]))
        else:
            m = np.array(row["member"], dtype=bool)
            if not m.any():
                continue
            t.append(row["t_s"])
            c.append(np.array(row["pos_ned"], dtype=float)[m].mean(axis=0))
            u = np.array(row["u_ned"], dtype=float)[m].mean(axis=0)
            push.append(float(np.linalg.norm(u)) * float(row["tuning"]["alpha"]))
    return np.array(t, dtype=float), np.array(c, dtype=float).reshape(-1, 3), np.array(push, dtype=float)


def effort(trial: Path) -> dict[str, float | None]:
    """duty_cycle, hand_path_m and mean_push of one trial (None when it has no recording)."""
    from vr_input.replay import load_recording

    path = trial / "inputs.jsonl"
    if not path.exists():
        return {"duty_cycle": None, "hand_path_m": None, "mean_push": None}
    _, times, _, pairs = load_recording(path)
    ticks = [json.loads(line) for line in (trial / "ticks.jsonl").read_text(encoding="utf-8").splitlines() if line]
    t_c, centroid, push = _centroids(ticks)
    active = np.array([[p.left.active_weight > 0, p.right.active_weight > 0] for p in pairs], dtype=bool)
    duty = float(active.any(axis=1).mean()) if len(pairs) else 0.0
    path_m = 0.0
    if len(t_c) and len(pairs) > 1:
        idx = np.clip(np.searchsorted(t_c, np.array(times), side="right") - 1, 0, len(t_c) - 1)
        rel = {h: np.array([getattr(p, h).pos_ned for p in pairs]) - centroid[idx] for h in ("left", "right")}
        for h in ("left", "right"):
            valid = np.array([getattr(p, h).valid for p in pairs], dtype=bool)
            step = np.linalg.norm(np.diff(rel[h], axis=0), axis=1)
            path_m += float(step[valid[1:] & valid[:-1]].sum())
    influenced = push[push > 0]
    return {"duty_cycle": duty, "hand_path_m": path_m, "mean_push": float(influenced.mean()) if influenced.size else 0.0}


def _row(trial: Path) -> dict[str, Any]:
    info = json.loads((trial / "trial.json").read_text(encoding="utf-8"))
    m = json.loads((trial / "metrics.json").read_text(encoding="utf-8"))
    row: dict[str, Any] = {k: info.get(k) for k in ("subject", "operator", "seed", "practice", "backend")}
    row["trial"] = info.get("trial")
    row["traversed"] = m.get("traversed")
    row["traverse_time_s"] = m.get("traverse_time_s")
    row["wall_contacts"] = m.get("wall_contact_agent_steps", m.get("agents_breached_wall"))
    for key in RETENTION_KEYS:
        row[key] = m.get(key)
    row.update(effort(trial))
    tlx_path = trial / "tlx.json"
    if tlx_path.exists():
        tlx = json.loads(tlx_path.read_text(encoding="utf-8"))
        for col in TLX_COLUMNS:
            row[col] = tlx.get(col.removeprefix("tlx_"))
        row["tlx_raw"] = float(np.mean([tlx[c.removeprefix("tlx_")] for c in TLX_COLUMNS]))
    row["_scenario_file"] = info.get("scenario_file")
    return row


def collect_trials(dirs: Iterable[Path]) -> list[dict[str, Any]]:
    """One row per trial directory (a folder with trial.json and metrics.json) under ``dirs``."""
    rows, seen = [], set()
    for d in dirs:
        for info in sorted(Path(d).rglob("trial.json")):
            trial = info.parent
            if trial.resolve() in seen or any(part.startswith(".") for part in trial.parts[-3:]):
                continue
            if (trial / "metrics.json").exists():
                seen.add(trial.resolve())
                rows.append(_row(trial))
    return rows


def _baseline(rows: list[dict[str, Any]], out: Path, say: Callable[[str], None]) -> list[dict[str, Any]]:
    """The scripted baseline on every (scenario, seed) the trials flew, run once and kept."""
    from scenarios.config import load_scenario

    from .protocol import TRIAL_SEEDS, TrialPlan
    from .runner import run_one

    kind = baseline_kind()
    done = {(r["_scenario_file"], r["seed"]) for r in rows if r["subject"] == "baseline"}
    wanted = sorted({(r["_scenario_file"], r["seed"], r["trial"]) for r in rows
                     if not r["practice"] and r["subject"] != "baseline" and r["_scenario_file"]},
                    key=lambda x: (x[0], x[2]))
    for scenario_file, seed, index in wanted:
        if (scenario_file, seed) in done:
            continue
        done.add((scenario_file, seed))
        base = Path(scenario_file)
        own = dict(load_scenario(base).operator)
        operator = own if own.get("kind") == kind else {"kind": kind}
        where = out / "baseline" / base.stem / kind
        where.mkdir(parents=True, exist_ok=True)
        plan = TrialPlan(index if seed in TRIAL_SEEDS else 0, seed, False)
        trial = where / plan.name
        if not trial.exists():
            run_one(plan, where, base, operator, "baseline", say=say)
        rows.append(_row(trial))
    return rows


def _summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        if not r["practice"]:
            groups.setdefault((r["subject"], r["operator"]), []).append(r)
    out = []
    for (subject, operator), rs in sorted(groups.items(), key=lambda kv: (kv[0][0] == "baseline", kv[0])):
        ok = [r for r in rs if r["traversed"]]
        mean = lambda key: (float(np.mean(v)) if (v := [r[key] for r in rs if r.get(key) is not None]) else None)  # noqa: E731
        out.append({"subject": subject, "operator": operator, "trials": len(rs), "success_rate": len(ok) / len(rs),
                    "traverse_time_s_median": float(np.median([r["traverse_time_s"] for r in ok])) if ok else None,
                    "wall_contacts_mean": mean("wall_contacts"), "duty_cycle_mean": mean("duty_cycle"),
                    "hand_path_m_mean": mean("hand_path_m"), "mean_push_mean": mean("mean_push"),
                    "tlx_raw_mean": mean("tlx_raw"), "baseline": subject == "baseline"})
    return out


def _write_csv(path: Path, rows: list[dict[str, Any]], columns: Iterable[str]) -> None:
    cols = list(columns)
    tmp = path.with_name(path.name + ".part")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({c: ("" if r.get(c) is None or (isinstance(r.get(c), float) and not math.isfinite(r[c]))
                            else r.get(c)) for c in cols})
    tmp.replace(path)


def _figure(path: Path, summary: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [f"{s['subject']}\n{s['operator']}" for s in summary]
    panels = (("success_rate", "task success (share of trials)"), ("traverse_time_s_median", "time to traverse (s, median)"),
              ("duty_cycle_mean", "engaged duty cycle"), ("hand_path_m_mean", "hand path relative to the swarm (m)"))
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.6), constrained_layout=True)
    for ax, (key, title) in zip(axes, panels, strict=True):
        values = [s[key] if s[key] is not None else 0.0 for s in summary]
        colours = ["#888888" if s["baseline"] else "#3b7dd8" for s in summary]
        ax.bar(range(len(summary)), values, color=colours)
        ax.set_xticks(range(len(summary)), labels, fontsize=8)
        ax.set_title(title, fontsize=9)
    fig.suptitle("trials per subject and operator (grey: the scripted baseline)", fontsize=10)
    tmp = path.with_name(path.stem + ".part.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def write_report(dirs: Iterable[Path], out: Path, *, baseline: bool = True,
                 say: Callable[[str], None] = print) -> dict[str, Any]:
    """trials.csv, summary.csv and summary.png in ``out``; returns {"rows", "summary", "figure"}."""
    out.mkdir(parents=True, exist_ok=True)
    rows = collect_trials([*dirs, out / "baseline"] if (out / "baseline").exists() else dirs)
    if not rows:
        raise ValueError("trial report: no trials (folders with trial.json and metrics.json) under "
                         + ", ".join(str(d) for d in dirs))
    if baseline:
        rows = _baseline(rows, out, say)
    rows.sort(key=lambda r: (r["subject"] == "baseline", r["subject"], r["operator"], r["trial"]))
    _write_csv(out / "trials.csv", rows, COLUMNS)
    summary = _summary(rows)
    _write_csv(out / "summary.csv", summary, list(summary[0]) if summary else ["subject"])
    figure: Path | None = out / "summary.png"
    try:
        _figure(figure, summary)
    except ImportError as exc:
        from gcs.extras import missing_extra

        say(f"trial report: figure skipped: {missing_extra(exc) or exc}")
        figure = None
    return {"rows": rows, "summary": summary, "figure": figure}
