"""Plots of a run directory, in the manner of the seed paper's figures (PNG and SVG).

- ``order.*``: p_group and m_group over time (the swarm's state).
- ``influence_centroid.*``: the gained influence α·ū against the centroid, per axis (Fig. 4's
  pulse response and Fig. 6's influence against centroid motion).
- ``trajectories3d.*``: every agent's path in 3-D with the walls and the centroid's
  ground-plane projection (Fig. 5); ``compare_trajectories3d.*`` puts two runs side by side.
- ``yaw.*``: the swarm's average yaw over time (Fig. 7), as the circular mean and as the
  arithmetic mean of yaw in (-180, 180], influenced ticks shaded; side by side in ``compare_yaw.*``.

Matplotlib runs on the Agg backend: no display is needed.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["load_run", "plot_compare", "plot_run", "plot_tradeoff", "swarm_yaw_deg"]

AXES = ("n", "e", "d")
AXIS_NAMES = {"n": "north", "e": "east", "d": "down"}


def load_run(run_dir: Path) -> dict[str, Any]:
    run_dir = Path(run_dir)
    metrics = json.loads((run_dir / "metrics.json").read_text()) if (run_dir / "metrics.json").exists() else {}
    resolved = json.loads((run_dir / "scenario.resolved.json").read_text()) if (run_dir / "scenario.resolved.json").exists() else {}
    with (run_dir / "timeseries.csv").open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        rows = [[float(v) if v != "" else np.nan for v in row] for row in reader]
    ts = {name: np.array([r[i] for r in rows]) for i, name in enumerate(header)}
    traj_path = run_dir / "trajectories.npz"
    traj = dict(np.load(traj_path)) if traj_path.exists() else None
    return {"dir": run_dir, "metrics": metrics, "resolved": resolved, "ts": ts, "traj": traj}


def _save(fig: plt.Figure, out_dir: Path, stem: str) -> list[Path]:
    paths = []
    for ext in ("png", "svg"):
        path = out_dir / f"{stem}.{ext}"
        fig.savefig(path, dpi=120, bbox_inches="tight")
        paths.append(path)
    plt.close(fig)
    return paths


def _title(run: dict[str, Any]) -> str:
    m = run["metrics"]
    return f"{m.get('scenario', run['dir'].name)} ({m.get('backend', '?')}), α={m.get('alpha', '?')}, seed {m.get('seed', '?')}"


def swarm_yaw_deg(heading_ned: np.ndarray) -> np.ndarray:
    """(T,) circular mean over agents of the yaw (deg, 0 = north, 90 = east) of (T,N,3) headings."""
    yaw = np.arctan2(heading_ned[..., 1], heading_ned[..., 0])
    return np.degrees(np.arctan2(np.sin(yaw).mean(axis=1), np.cos(yaw).mean(axis=1)))


def _break_wraps(t: np.ndarray, yaw_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Insert gaps where the angle wraps through ±180 deg, so no vertical lines cross the plot."""
    jumps = np.flatnonzero(np.abs(np.diff(yaw_deg)) > 180.0) + 1
    return np.insert(t.astype(float), jumps, np.nan), np.insert(yaw_deg.astype(float), jumps, np.nan)


def _order(run: dict[str, Any], out_dir: Path) -> list[Path]:
    ts = run["ts"]
    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.plot(ts["t"], ts["p_group"], label="polarisation $p_{group}$")
    ax.plot(ts["t"], ts["m_group"], label="milling $m_{group}$")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("order parameter (–)")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    ax.set_title(_title(run))
    return _save(fig, out_dir, "order")


def _influence_centroid(run: dict[str, Any], out_dir: Path) -> list[Path]:
    ts = run["ts"]
    alpha = ts["alpha"]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, axis in zip(axes, AXES):
        ax.plot(ts["t"], ts[f"centroid_{axis}"], color="tab:blue", label=f"centroid {AXIS_NAMES[axis]} (m)")
        ax.set_ylabel(f"centroid {axis} (m)", color="tab:blue")
        ax.grid(alpha=0.3)
        twin = ax.twinx()
        twin.plot(ts["t"], alpha * ts[f"u_{axis}"], color="tab:red", lw=1.2, label="α·ū")
        twin.set_ylabel(f"α·ū_{axis} (–)", color="tab:red")
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(f"influence against centroid — {_title(run)}")
    return _save(fig, out_dir, "influence_centroid")


def _draw_walls(ax: Any, resolved: dict[str, Any], east_lim: tuple[float, float], down_lim: tuple[float, float]) -> None:
    for wall in resolved.get("environment.walls", []) or []:
        n = wall["north_m"]
        for e0, e1 in ((east_lim[0], wall["gap_east_min_m"]), (wall["gap_east_max_m"], east_lim[1])):
            if e1 <= e0:
                continue
            ee, hh = np.meshgrid([e0, e1], [-down_lim[0], -down_lim[1]])
            ax.plot_surface(np.full_like(ee, n), ee, hh, color="grey", alpha=0.35, linewidth=0)


def _trajectories(ax: Any, run: dict[str, Any]) -> None:
    traj = run["traj"]
    pos = traj["pos_ned"]  # (T,N,3)
    for i in range(pos.shape[1]):
        ax.plot(pos[:, i, 0], pos[:, i, 1], -pos[:, i, 2], lw=0.6, alpha=0.7)
    centre = pos.mean(axis=1)
    ground = 0.0 if run["resolved"].get("environment.ground") else float(np.nanmin(-pos[..., 2]))
    ax.plot(centre[:, 0], centre[:, 1], np.full(len(centre), ground), color="0.25", lw=2.0, label="centroid (ground projection)")
    east_lim = (float(np.nanmin(pos[..., 1])) - 5, float(np.nanmax(pos[..., 1])) + 5)
    for wall in run["resolved"].get("environment.walls", []) or []:
        east_lim = (min(east_lim[0], wall["gap_east_min_m"] - 10), max(east_lim[1], wall["gap_east_max_m"] + 10))
    down_lim = (ground * -1.0, float(np.nanmin(pos[..., 2])) - 5)
    _draw_walls(ax, run["resolved"], east_lim, down_lim)
    # true proportions (within limits) so a narrow gap looks narrow
    spans = np.array([np.ptp(pos[..., 0]) + 10, east_lim[1] - east_lim[0], down_lim[0] - down_lim[1]])
    ax.set_box_aspect(tuple(np.clip(spans / spans.max(), 0.4, 1.0)))
    ax.set_xlabel("north (m)")
    ax.set_ylabel("east (m)")
    ax.set_zlabel("altitude (m)")
    ax.set_title(_title(run), fontsize=9)
    ax.legend(loc="upper left", fontsize=8)


def _trajectories3d(run: dict[str, Any], out_dir: Path) -> list[Path]:
    if run["traj"] is None:
        return []
    fig = plt.figure(figsize=(8, 6))
    _trajectories(fig.add_subplot(projection="3d"), run)
    return _save(fig, out_dir, "trajectories3d")


def _yaw_series(run: dict[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """The swarm's average yaw: the vehicles' own ATTITUDE (sitl) or their headings (kinematic)."""
    ts = run["ts"]
    if "yaw_mean_deg" in ts and np.isfinite(ts["yaw_mean_deg"]).any():
        return ts["t"], ts["yaw_mean_deg"]
    if run["traj"] is None:
        return None
    return run["traj"]["t"], swarm_yaw_deg(run["traj"]["heading_ned"])


def _yaw_lines(ax: plt.Axes, run: dict[str, Any], series: tuple[np.ndarray, np.ndarray]) -> None:
    """The circular mean (purple) and, where recorded, the arithmetic mean of yaw in (-180, 180]
    (orange: about 0 for a mill, the paper's "hovers around zero")."""
    ax.plot(*_break_wraps(*series), color="tab:purple", label="circular mean")
    ts = run["ts"]
    if "yaw_arith_mean_deg" in ts and np.isfinite(ts["yaw_arith_mean_deg"]).any():
        ax.plot(ts["t"], ts["yaw_arith_mean_deg"], color="tab:orange", lw=0.9, label="arithmetic mean in (−180°, 180°]")
        ax.legend(fontsize=8, loc="upper right")
    if "influenced" in ts and np.nansum(ts["influenced"]) > 0:
        on = ts["influenced"] > 0
        ax.fill_between(ts["t"], -180, 180, where=on, color="tab:red", alpha=0.08, lw=0)


def _yaw(run: dict[str, Any], out_dir: Path) -> list[Path]:
    series = _yaw_series(run)
    if series is None:
        return []
    fig, ax = plt.subplots(figsize=(8, 3.2))
    _yaw_lines(ax, run, series)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("average yaw (deg)")
    ax.set_ylim(-180, 180)
    ax.grid(alpha=0.3)
    ax.set_title(f"swarm average yaw — {_title(run)}")
    return _save(fig, out_dir, "yaw")


def plot_run(run_dir: Path) -> list[Path]:
    """Every single-run figure into ``run_dir``; returns the files written."""
    run = load_run(run_dir)
    out: list[Path] = []
    for fn in (_order, _influence_centroid, _trajectories3d, _yaw):
        out += fn(run, Path(run_dir))
    return out


def plot_compare(run_a: Path, run_b: Path, out_dir: Path) -> list[Path]:
    """Two runs side by side (e.g. α=0 beside α=5): 3-D trajectories and average yaw."""
    a, b = load_run(run_a), load_run(run_b)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    if a["traj"] is not None and b["traj"] is not None:
        fig = plt.figure(figsize=(14, 6))
        for k, run in enumerate((a, b)):
            _trajectories(fig.add_subplot(1, 2, k + 1, projection="3d"), run)
        written += _save(fig, out_dir, "compare_trajectories3d")
    ya, yb = _yaw_series(a), _yaw_series(b)
    if ya is not None and yb is not None:
        fig, axes = plt.subplots(1, 2, figsize=(14, 3.2), sharey=True)
        for ax, run, series in zip(axes, (a, b), (ya, yb)):
            _yaw_lines(ax, run, series)
            ax.set_xlabel("time (s)")
            ax.set_title(_title(run), fontsize=9)
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("average yaw (deg)")
        axes[0].set_ylim(-180, 180)
        written += _save(fig, out_dir, "compare_yaw")
    return written


def plot_tradeoff(rows: list[dict[str, Any]], out_path: Path, *, title: str = "") -> Path:
    """Task success (traverse rate) against autonomy retained (autonomy_share_during), one point
    per α, one series per setting of the other swept keys; error bars: s.d. over seeds
    (autonomy) and the binomial standard error (rate). Beside it, m_group_during against α."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    series: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        others = {k: v for k, v in row.items() if "." in k and k != "influence.alpha"}
        label = ", ".join(f"{k.split('.')[-1]} = {v:g}" if isinstance(v, (int, float)) else f"{k.split('.')[-1]} = {v}"
                          for k, v in others.items()) or "all"
        series.setdefault(label, []).append(row)
    for label, pts in series.items():
        pts = sorted(pts, key=lambda r: r.get("influence.alpha") or 0.0)
        x = [r["autonomy_share_during_mean"] for r in pts]
        y = [r["traverse_rate"] if r["traverse_rate"] is not None else np.nan for r in pts]
        line = ax.errorbar(x, y, xerr=[r["autonomy_share_during_sd"] or 0.0 for r in pts],
                           yerr=[r["traverse_rate_se"] or 0.0 for r in pts], marker="o", capsize=3, label=label)
        for r, xi, yi in zip(pts, x, y):
            ax.annotate(f"α={r.get('influence.alpha', '?'):g}", (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=8)
        alphas = [r.get("influence.alpha") or 0.0 for r in pts]
        ax2.errorbar(alphas, [r["m_group_during_mean"] if r["m_group_during_mean"] is not None else np.nan for r in pts],
                     yerr=[r["m_group_during_sd"] or 0.0 for r in pts], marker="o", capsize=3,
                     color=line.lines[0].get_color(), label=label)
    ax.set_xlabel("autonomy retained: autonomy_share_during (α = 0: 1 by definition)")
    ax.set_ylabel("task success: traverse rate over seeds")
    ax.set_xlim(0, 1.05)
    ax.set_ylim(-0.05, 1.05)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax2.set_xlabel("α")
    ax2.set_ylabel("m_group_during (α = 0: whole run after settling)")
    ax2.set_ylim(0, 1)
    ax2.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.savefig(out_path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out_path
