"""One scenario run: load the file, fly it on a backend, write its run directory.

``execute`` is what ``swarmgcs run`` (apps/run.py), ``swarmgcs reproduce`` and the vehicle
bench call; both backends sit beside it in this package: ``scenarios.kinematic`` (the model
alone) and ``scenarios.sitl`` (simulated vehicles over MAVLink through the real loop).
"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.extras import missing_extra
from gcs.logs import run_log
from scenarios.config import load_scenario

if TYPE_CHECKING:
    from scenarios.sitl import SitlOptions

__all__ = ["BACKENDS", "SITL_SPEED_LOCKSTEP", "execute", "sitl_speed_factor"]

BACKENDS = ("kinematic", "sitl")
SITL_SPEED_LOCKSTEP = 10.0  # lockstep's default ceiling: 16 F450s + the GCS reach it on a quiet 2-core box


def sitl_speed_factor(speed_factor: float | None, lockstep: bool) -> float:
    """The speed factor a sitl run uses: as given, else lockstep's ceiling, else real time."""
    if speed_factor is not None:
        return speed_factor
    return SITL_SPEED_LOCKSTEP if lockstep else 1.0

log = logging.getLogger(__name__)


def execute(scenario_path: str | Path, *, backend: str, out_dir: Path, overrides: dict[str, Any],
            speed_factor: float = 1.0, plots: bool = True, quiet: bool = False,
            record_path: Path | None = None, sitl_options: SitlOptions | None = None, twin: bool = True,
            twin_cache: Path | None = None) -> dict[str, Any]:
    """Run one scenario and write its directory; returns the metrics. Raises ScenarioError on bad input.

    With ``twin`` (and an operator and alpha > 0) the alpha = 0 twin of the same seed is flown
    on the same backend, or found in ``twin_cache`` (scenarios.twin), and the retention figures
    against it join the metrics (gcs.loop.retention)."""
    from scenarios.output import staged_run_dir, write_json, write_timeseries, write_trajectories
    from gcs.loop.metrics import TIMESERIES_COLUMNS
    from scenarios.progress import Progress

    scenario = load_scenario(scenario_path, overrides)
    progress = Progress(f"{scenario.name} ({backend})", scenario.duration_s, enabled=not quiet)
    wall_start = time.monotonic()
    with staged_run_dir(out_dir) as stage, run_log(stage):  # DIR/swarmgcs.log, beside tlogs/
        log.info("run %s: backend %s, %d agents, %.1f s simulated, out %s", scenario.name, backend,
                 scenario.n_agents, scenario.duration_s, out_dir)
        from gcs.loop.retention import run_arrays, save_arrays
        from scenarios import twin as twins

        ret = None
        if backend == "kinematic" and twin:
            result, arrays, ret = twins.kinematic_with_twin(scenario_path, overrides, twin_cache, progress.update,
                                                            record_path)
        elif backend == "kinematic":
            from scenarios.kinematic import run_kinematic

            result = run_kinematic(scenario, progress=progress.update, record_path=record_path)
            arrays = run_arrays(result.recorder)
        else:
            from scenarios.sitl import run_sitl

            # writes DIR/tlogs/ itself; its metrics add vehicles_lost, offboard_dropouts, ...
            kw = {} if sitl_options is None else {"options": sitl_options}  # scenarios.sitl.SitlOptions
            result = run_sitl(scenario, stage, speed_factor=speed_factor, progress=progress.update,
                              record_path=record_path, **kw)
            arrays = run_arrays(result.recorder)
            if twin and twins.wants_twin(scenario):
                def fly_twin(path: str | Path, out: Path, over: dict[str, Any]) -> None:
                    execute(path, backend=backend, out_dir=out, overrides=over, speed_factor=speed_factor,
                            plots=False, quiet=True, sitl_options=sitl_options, twin=False)

                log.info("run %s: flying the alpha = 0 twin (or finding it cached)", scenario.name)
                twin_arrays, twin_metrics, where = twins.ensure_twin(scenario_path, overrides, backend, fly_twin, twin_cache)
                ret = twins.retention_for(arrays, twin_arrays, twin_metrics, where)
        recorder = result.recorder
        save_arrays(stage / "retention.npz", arrays)
        progress.update(scenario.duration_s)
        progress.close()
        metrics = {
            "scenario": scenario.name,
            "scenario_file": str(scenario_path),
            "backend": backend,
            "seed": scenario.seed,
            "n_agents": scenario.n_agents,
            "alpha": scenario.tuning.alpha,
            "K_diag": [float(x) for x in scenario.tuning.K.diagonal()],
            "B_diag": [float(x) for x in scenario.tuning.B.diagonal()],
            "operator": scenario.operator.get("kind", "none"),
            **result.metrics,
            "wall_time_s": round(time.monotonic() - wall_start, 3),
        }
        if ret is not None:  # the twin's figures replace the during-vs-before ones of the same names
            metrics["nn_ks_during_vs_before"] = metrics.get("nn_ks_during")
            metrics.update(ret)
        write_json(stage / "metrics.json", metrics)
        write_json(stage / "scenario.resolved.json", dict(scenario.values))
        write_timeseries(stage / "timeseries.csv", TIMESERIES_COLUMNS, recorder.timeseries())
        traj = recorder.trajectories()
        if traj is not None:
            write_trajectories(stage / "trajectories.npz", traj)
        if plots:
            try:
                from scenarios.plots import plot_run
            except ImportError as exc:  # matplotlib missing: keep the run, say so once
                plot_run = None
                print(f"run: plots skipped: {missing_extra(exc) or exc} (swarmgcs plot {out_dir} draws them later)",
                      file=sys.stderr)
            if plot_run is not None:
                plot_run(stage)
        log.info("run %s: done in %.1f s wall", scenario.name, time.monotonic() - wall_start)
    return metrics
