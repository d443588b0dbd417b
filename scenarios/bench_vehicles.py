"""``swarmgcs bench vehicles``: the vehicles alone (``vehicles.bench``), then 16 F450s with the GCS.

The second part flies ``scenarios/milling.toml`` through the sitl backend (the path of
``swarmgcs run --backend sitl`` and ``reproduce``): 16 JSBSim F450s in two vehicle processes, the
GCS in this one, in lockstep with a ceiling far above what the box can do (so the achieved factor
is the box's), and, without ``--quick``, on free-running clocks at 6x for comparison. Per row:
the factor achieved while the swarm flew, setpoints per vehicle per simulated second, late loop
ticks, vehicles lost, and CPU seconds per simulated second of the GCS and of the vehicles. The
last column is what decides the speed on a quiet machine: about cores / (GCS + vehicles) when
the processes run side by side, less in lockstep where part of each period is serial.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["main"]

SCENARIO = Path(__file__).resolve().parent / "milling.toml"


def _fly(speed_factor: float, lockstep: bool, fly_s: float, offset: int) -> dict:
    from scenarios.sitl import SitlOptions
    from scenarios.run import execute

    with tempfile.TemporaryDirectory(prefix="swarmgcs-bench-") as tmp:
        return execute(SCENARIO, backend="sitl", out_dir=Path(tmp) / "run", plots=False, quiet=True,
                       overrides={"vehicles.model": "f450", "vehicles.count": 16, "run.duration_s": fly_s,
                                  "run.record_trajectories": False},
                       speed_factor=speed_factor,
                       sitl_options=SitlOptions(port_offset=offset, lockstep=lockstep, tick_log=False))


def main(quick: bool = False) -> int:
    from vehicles import bench as vehicles_bench

    status = int(vehicles_bench.main(quick=quick) or 0)
    fly_s = 15.0 if quick else 40.0
    offset = 5000 + (os.getpid() % 40) * 100  # beside PX4's own ports and other runs
    cores = len(os.sched_getaffinity(0))
    runs = [("lockstep, ceiling 50x", 50.0, True)]
    if not quick:
        runs.append(("own clocks at 6x", 6.0, False))
    print(f"16 f450 + the GCS (milling, {fly_s:.0f} s of swarm flight, sitl backend, 2 vehicle processes):")
    print(f"  {'mode':24s} {'achieved x':>10s} {'setpoint Hz':>12s} {'late ticks':>11s} {'lost':>5s} "
          f"{'CPU s/sim s GCS':>16s} {'vehicles':>9s} {'total':>7s} {'cores/total':>12s}")
    for name, k, lockstep in runs:
        try:
            m = _fly(k, lockstep, fly_s, offset)
        except Exception as exc:  # noqa: BLE001 - report and go on
            print(f"  {name:24s} failed: {exc}")
            status = 1
            continue
        gcs, veh = m["cpu_s_per_sim_s_gcs"], m["cpu_s_per_sim_s_vehicles"]
        total = gcs + veh
        print(f"  {name:24s} {m['speed_factor_achieved']:>10.2f} {m['setpoint_rate_hz']:>12.2f} "
              f"{m['loop_late_ticks_swarm']:>11d} {m['vehicles_lost']:>5d} {gcs:>16.3f} {veh:>9.3f} {total:>7.3f} "
              f"{cores / total if total > 0 else float('nan'):>12.1f}")
    load = os.getloadavg()
    print(f"  (load average {load[0]:.2f} / {load[1]:.2f} on {cores} cores while this ran: the achieved factor "
          f"falls with the load, the CPU per simulated second much less)")
    return status
