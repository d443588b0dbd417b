"""Parameter sweeps over scenario keys on the kinematic backend, locally or on Dask.

A sweep file (TOML)::

    scenario = "canyon.toml"          # relative to the sweep file
    mode = "grid"                     # or "random"
    samples = 20                      # random mode: how many points
    seed = 0                          # random mode: sampling seed
    metric = "traversed"              # what the summary plot shows (default: traversed or p_group_mean)
    plot = "tradeoff"                 # also: OUT/tradeoff.csv and OUT/<sweep name>.png (docs/scenarios.md)

    [fixed]                           # applied to every run
    "run.duration_s" = 90

    [grid]                            # grid mode: every combination
    "influence.alpha" = [0, 2, 5]
    "influence.K" = [0.5, 1.0]
    "run.seed" = [1, 2, 3]

    [random]                          # random mode: a range or a list of choices per key
    "influence.alpha" = { min = 0, max = 10 }
    "run.seed" = { choices = [1, 2, 3] }

Every point is validated before anything runs. Each finished point is written at once to
``OUT/points/<id>.json`` (atomically), so an interrupted sweep resumes where it stopped: points
that finished are not run again, points that failed are retried. ``OUT/results.csv`` (one row
per point: its parameters, status, error and scalar metrics) and ``OUT/summary.png``/``.svg``
are rebuilt from those files at the end; with ``plot = "tradeoff"`` also ``OUT/tradeoff.csv``
(one row per setting, seeds pooled: ``scenarios.tradeoff``) and ``OUT/<sweep name>.png``.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import logging
import math
import os
import sys
import tomllib
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs.extras import missing_extra
from gcs.logs import setup_from_env
from scenarios.catalog import shipped_names, shipped_path
from scenarios.config import ScenarioError, load_scenario, read_text_file

__all__ = ["SweepPlan", "SweepError", "load_sweep", "run_point", "run_sweep", "write_results"]

log = logging.getLogger(__name__)

SWEEP_KEYS = {"scenario", "mode", "samples", "seed", "metric", "plot", "fixed", "grid", "random"}
PLOTS = ("summary", "tradeoff")


class SweepError(ScenarioError):
    """A bad sweep file; one line naming the file and key."""


@dataclass(frozen=True)
class SweepPlan:
    source: Path
    scenario: Path
    points: tuple[dict[str, Any], ...]  # each: the overrides of one run (fixed + swept)
    swept_keys: tuple[str, ...]
    metric: str | None
    plot: str = "summary"

    def point_id(self, overrides: Mapping[str, Any]) -> str:
        """A point's cache name: its overrides, the scenario file's bytes, and the code and
        package version that run it (a stored point of older code or another scenario file is
        never reused as this one)."""
        from scenarios.twin import code_hash, package_version

        h = hashlib.sha1(json.dumps(overrides, sort_keys=True, default=str).encode())
        h.update(self.scenario.read_bytes())
        h.update(f"{code_hash()} {package_version()}".encode())
        return h.hexdigest()[:12]


def _fail(source: Path, key: str, message: str) -> SweepError:
    return SweepError(f"{source}: {key}: {message}")


def load_sweep(path: str | Path) -> SweepPlan:
    source = Path(path)
    try:
        text = read_text_file(source)
    except ScenarioError as exc:
        raise SweepError(str(exc)) from None
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{source}: not valid TOML: {exc}") from None
    import difflib

    for key in table:
        if key not in SWEEP_KEYS:
            close = difflib.get_close_matches(key, sorted(SWEEP_KEYS), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise _fail(source, key, f"unknown key{hint}; keys: {', '.join(sorted(SWEEP_KEYS))}")
    if not isinstance(table.get("scenario"), str) or not table["scenario"].strip() or "\0" in table["scenario"]:
        raise _fail(source, "scenario", "required: the scenario file to sweep (relative to the sweep file)")
    scenario = (source.parent / table["scenario"]).resolve()
    if not scenario.exists() and table["scenario"] in shipped_names():  # scenario = "canyon": the shipped one
        scenario = shipped_path(table["scenario"])
    mode = table.get("mode", "grid")
    if mode not in ("grid", "random"):
        raise _fail(source, "mode", f"expected 'grid' or 'random', got {mode!r}")
    fixed = table.get("fixed", {})
    if not isinstance(fixed, Mapping):
        raise _fail(source, "fixed", "expected a table of scenario keys")
    if mode == "grid":
        grid = table.get("grid")
        if not isinstance(grid, Mapping) or not grid:
            raise _fail(source, "grid", "expected a table of scenario keys, each with a list of values")
        for key, values in grid.items():
            if not isinstance(values, list) or not values:
                raise _fail(source, f"grid.{key}", "expected a non-empty list of values")
        swept = tuple(grid)
        combos = itertools.product(*(grid[k] for k in swept))
        points = [{**fixed, **dict(zip(swept, combo))} for combo in combos]
    else:
        spec = table.get("random")
        if not isinstance(spec, Mapping) or not spec:
            raise _fail(source, "random", "expected a table of scenario keys with {min, max} or {choices}")
        samples = table.get("samples", 10)
        if not isinstance(samples, int) or isinstance(samples, bool) or samples < 1:
            raise _fail(source, "samples", f"expected an integer >= 1, got {samples!r}")
        seed = table.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise _fail(source, "seed", f"expected an integer >= 0, got {seed!r}")
        rng = np.random.default_rng(seed)
        swept = tuple(spec)
        points = []
        for _ in range(samples):
            point = dict(fixed)
            for key, rule in spec.items():
                if isinstance(rule, Mapping) and "choices" in rule and isinstance(rule["choices"], list) and rule["choices"]:
                    point[key] = rule["choices"][int(rng.integers(len(rule["choices"])))]
                elif isinstance(rule, Mapping) and {"min", "max"} <= set(rule):
                    lo, hi = rule["min"], rule["max"]
                    if (not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                for v in (lo, hi)) or hi < lo):
                        raise _fail(source, f"random.{key}", f"expected finite numbers with min <= max, got {dict(rule)!r}")
                    point[key] = float(rng.uniform(lo, hi))
                else:
                    raise _fail(source, f"random.{key}", "expected { min = .., max = .. } or { choices = [..] }")
            points.append(point)
    # validate every point before anything runs
    for point in points:
        try:
            load_scenario(scenario, point)
        except ScenarioError as exc:
            raise SweepError(f"{source}: point {json.dumps(point, default=str)}: {exc}") from None
    metric = table.get("metric")
    if metric is not None and not isinstance(metric, str):
        raise _fail(source, "metric", f"expected a metric name, got {metric!r}")
    plot = table.get("plot", "summary")
    if plot not in PLOTS:
        raise _fail(source, "plot", f"expected one of {', '.join(PLOTS)}, got {plot!r}")
    if plot == "tradeoff" and "influence.alpha" not in swept:
        raise _fail(source, "plot", "'tradeoff' plots one point per influence.alpha: sweep influence.alpha")
    return SweepPlan(source=source, scenario=scenario, points=tuple(points), swept_keys=swept, metric=metric, plot=plot)


def run_point(scenario_path: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """Run one point on the kinematic backend; never raises (a failure is a result)."""
    try:
        from scenarios.kinematic import run_kinematic

        result = run_kinematic(load_scenario(scenario_path, overrides))
        metrics = {k: v for k, v in result.metrics.items() if isinstance(v, (bool, int, float, str)) or v is None}
        log.info("point %s: ok", json.dumps(overrides, default=str, sort_keys=True))
        return {"status": "ok", "error": "", "metrics": metrics}
    except Exception as exc:  # noqa: BLE001 - the sweep records every failure instead of dying
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        log.warning("point %s: failed: %s", json.dumps(overrides, default=str, sort_keys=True), last)
        return {"status": "failed", "error": last, "metrics": {}}


def _write_point(path: Path, record: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, default=str, sort_keys=True), encoding="utf-8")
    os.replace(tmp, path)


def _load_points(points_dir: Path) -> dict[str, dict[str, Any]]:
    out = {}
    for p in sorted(points_dir.glob("*.json")):
        try:
            out[p.stem] = json.loads(p.read_text(encoding="utf-8"))
        except json.JSONDecodeError:
            continue  # a torn file cannot exist (atomic rename), but never trust the disk blindly
    return out


def _submitter(scheduler: str, workers: int | None) -> tuple[Callable[..., Any], Callable[[Iterable[Any]], Iterable[Any]], Callable[[], None]]:
    """(submit, as_completed, close) for local processes or a Dask scheduler address."""
    if scheduler == "local":
        from concurrent.futures import ProcessPoolExecutor, as_completed

        pool = ProcessPoolExecutor(max_workers=workers or max(1, (os.cpu_count() or 2)), initializer=setup_from_env)
        return pool.submit, as_completed, lambda: pool.shutdown(wait=True, cancel_futures=True)
    from dask.distributed import Client, as_completed as dask_completed

    client = Client(scheduler, timeout="20s")

    def submit(fn: Callable[..., Any], *args: Any) -> Any:
        return client.submit(fn, *args, pure=False)

    return submit, dask_completed, client.close


def run_sweep(plan: SweepPlan, out_dir: Path, *, scheduler: str = "local", workers: int | None = None,
              log: Callable[[str], None] = print) -> list[dict[str, Any]]:
    out_dir = Path(out_dir)
    points_dir = out_dir / "points"
    points_dir.mkdir(parents=True, exist_ok=True)
    done = _load_points(points_dir)
    todo = []
    for overrides in plan.points:
        pid = plan.point_id(overrides)
        if done.get(pid, {}).get("status") == "ok":
            continue
        todo.append((pid, overrides))
    log(f"sweep: {len(plan.points)} points, {len(plan.points) - len(todo)} already finished, {len(todo)} to run on {scheduler}")
    if todo:
        submit, as_completed, close = _submitter(scheduler, workers)
        try:
            futures = {submit(run_point, str(plan.scenario), overrides): (pid, overrides) for pid, overrides in todo}
            for k, fut in enumerate(as_completed(list(futures)), start=1):
                pid, overrides = futures[fut]
                try:
                    outcome = fut.result()
                except Exception as exc:  # noqa: BLE001 - a worker that died is a failed point
                    outcome = {"status": "failed", "error": f"worker: {type(exc).__name__}: {exc}", "metrics": {}}
                record = {"id": pid, "params": overrides, **outcome}
                _write_point(points_dir / f"{pid}.json", record)
                log(f"sweep: {k}/{len(todo)} {pid} {record['status']}{': ' + record['error'] if record['error'] else ''}")
        finally:
            close()
    records = [_load_points(points_dir)[plan.point_id(o)] for o in plan.points]
    write_results(plan, records, out_dir)
    return records


def _scalar(value: Any) -> Any:
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    return value


def write_results(plan: SweepPlan, records: list[dict[str, Any]], out_dir: Path) -> None:
    param_keys = sorted({k for r in records for k in r["params"]})
    metric_keys = sorted({k for r in records for k in r["metrics"]})
    tmp = out_dir / "results.csv.tmp"
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(["id", "status", "error", *param_keys, *metric_keys])
        for r in records:
            writer.writerow([r["id"], r["status"], r["error"], *(_scalar(r["params"].get(k, "")) for k in param_keys),
                             *(_scalar(r["metrics"].get(k, "")) for k in metric_keys)])
    os.replace(tmp, out_dir / "results.csv")
    if plan.plot == "tradeoff":
        from scenarios.tradeoff import tradeoff_rows, write_tradeoff_csv

        rows = tradeoff_rows(records, plan.swept_keys)
        if rows:
            write_tradeoff_csv(rows, out_dir / "tradeoff.csv")
    try:
        _summary_plot(plan, records, out_dir)
        if plan.plot == "tradeoff" and rows:
            from scenarios.plots import plot_tradeoff

            plot_tradeoff(rows, out_dir / f"{plan.source.stem}.png", title=f"{plan.scenario.stem}: {plan.source.stem}")
    except ImportError as exc:  # matplotlib missing: results.csv stands, the figure does not
        if missing_extra(exc) is None:
            raise
        print(f"sweep: summary.png skipped: {missing_extra(exc)}", file=sys.stderr)


def _summary_plot(plan: SweepPlan, records: list[dict[str, Any]], out_dir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in records if r["status"] == "ok"]
    if not ok:
        return
    metric = plan.metric or ("traversed" if ok[0]["metrics"].get("traversed") is not None else "p_group_mean")
    axes_keys = [k for k in plan.swept_keys if k != "run.seed"][:2] or list(plan.swept_keys[:1])

    def label(v: Any) -> str:
        return json.dumps(v) if not isinstance(v, float) else f"{v:.3g}"

    def value(r: dict[str, Any]) -> float:
        v = r["metrics"].get(metric)
        return float(v) if isinstance(v, (int, float, bool)) and v is not None else math.nan

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    if len(axes_keys) == 2:
        xs = sorted({label(r["params"][axes_keys[0]]) for r in ok}, key=_sort_key)
        ys = sorted({label(r["params"][axes_keys[1]]) for r in ok}, key=_sort_key)
        grid = np.full((len(ys), len(xs)), np.nan)
        for iy, y in enumerate(ys):
            for ix, x in enumerate(xs):
                vals = [value(r) for r in ok if label(r["params"][axes_keys[0]]) == x and label(r["params"][axes_keys[1]]) == y]
                if vals:
                    grid[iy, ix] = np.nanmean(vals)
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(xs)), xs)
        ax.set_yticks(range(len(ys)), ys)
        ax.set_xlabel(axes_keys[0])
        ax.set_ylabel(axes_keys[1])
        for iy in range(len(ys)):
            for ix in range(len(xs)):
                if math.isfinite(grid[iy, ix]):
                    ax.text(ix, iy, f"{grid[iy, ix]:.2f}", ha="center", va="center", color="w", fontsize=9)
        fig.colorbar(im, ax=ax, label=f"mean {metric}")
    else:
        key = axes_keys[0]
        xs = sorted({label(r["params"][key]) for r in ok}, key=_sort_key)
        means = [np.nanmean([value(r) for r in ok if label(r["params"][key]) == x]) for x in xs]
        ax.plot(range(len(xs)), means, marker="o")
        ax.set_xticks(range(len(xs)), xs)
        ax.set_xlabel(key)
        ax.set_ylabel(f"mean {metric}")
        ax.grid(alpha=0.3)
    n_failed = len(records) - len(ok)
    ax.set_title(f"{plan.scenario.stem}: {metric} ({len(ok)} runs{f', {n_failed} failed' if n_failed else ''})")
    for ext in ("png", "svg"):
        fig.savefig(out_dir / f"summary.{ext}", dpi=110, bbox_inches="tight")
    plt.close(fig)


def _sort_key(text: str) -> tuple[int, float, str]:
    try:
        return (0, float(text), text)
    except ValueError:
        return (1, 0.0, text)
