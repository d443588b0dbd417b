"""``swarmgcs run SCENARIO --backend sitl``: the scenario flown by simulated vehicles over MAVLink.

    run_sitl(scenario, out_dir, speed_factor=K, progress=cb) -> SitlResult(metrics, recorder)

launches the scenario's vehicles (``swarmgcs vehicles``, their public CLI) on PX4's SITL ports
around the scenario's world reference, brings them up (heard, aligned, armed, take-off to
separated heights around the spawn altitude, OFFBOARD), flies ``run.duration_s`` of simulated
time through the real loop, lands, disarms and stops every process. The metrics are the
kinematic backend's (same ``MetricsRecorder``) plus ``vehicles_lost``, ``offboard_dropouts``,
``setpoint_rate_hz`` and the bring-up tables; tlogs go to ``OUT/tlogs/``, the per-tick log to
``OUT/ticks.jsonl``. A fleet that cannot be brought up raises :class:`SitlBringUpError` naming
the vehicles and why.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gcs.frames import GeoPoint
from gcs.link import EventKind, LinkConfig
from gcs.link.codec import SigningConfig
from gcs.loop.api import Gcs, GcsConfig
from gcs.loop.metrics import MetricsRecorder, StepDetail, make_recorder
from gcs.loop.preflight import PreflightPolicy
from gcs.loop.lockstep import LockstepClock
from gcs.loop.link_options import LinkOptions
from gcs.loop.runner import LoopConfig, LoopSnapshot
from gcs.loop.tick import TickOutput
from gcs.loop.vehicles_proc import VehicleLaunchError, VehicleSpec, VehiclesProcess
from gcs.types import ControllerPair, SwarmView
from px4_contract import DllAction, GeofenceAction, OffboardLossAction
from scenarios.config import Scenario

__all__ = ["SitlBringUpError", "SitlOptions", "SitlResult", "failsafe_policy", "run_sitl"]

log = logging.getLogger(__name__)


class SitlBringUpError(RuntimeError):
    """The fleet could not be brought up; ``str()`` names the vehicles that failed and why."""


@dataclass(frozen=True, slots=True)
class SitlOptions:
    port_offset: int = 0  # 0: PX4's own ports (a real SITL drops in); tests shift them
    processes: int | None = None  # vehicle OS processes (None: one per core, at most one per vehicle)
    takeoff_separation_m: float = 1.0
    bring_up_timeout_s: float = 60.0  # simulated seconds for take-off
    signing_key_file: Path | None = None
    tick_log: bool = True
    # the GCS and the vehicles on one clock (gcs.loop.lockstep): exact rates, never a late tick,
    # as fast as the CPUs allow up to the speed factor; False: each on its own scaled wall clock
    lockstep: bool = True
    link: LinkOptions = LinkOptions()  # --gcs-link, --mav-sysid, --mav-compid
    override_preflight: bool = False  # start the swarm even if a vehicle would not fail safe


@dataclass(frozen=True, eq=False)
class SitlResult:
    metrics: dict[str, Any]
    recorder: MetricsRecorder  # the runner's shared recorder (same metrics as kinematic)
    bring_up: dict[str, str] = field(default_factory=dict)


FAILSAFE_PARAMETERS = {  # scenario key -> (PX4 parameter, {choice: value} or None for a number)
    "failsafe.offboard_loss_timeout_s": ("COM_OF_LOSS_T", None),
    "failsafe.offboard_loss_action": ("COM_OBL_RC_ACT", {
        "hold": OffboardLossAction.HOLD, "return": OffboardLossAction.RETURN, "land": OffboardLossAction.LAND,
        "terminate": OffboardLossAction.TERMINATE, "disarm": OffboardLossAction.DISARM}),
    "failsafe.datalink_loss_timeout_s": ("COM_DL_LOSS_T", None),
    "failsafe.datalink_loss_action": ("NAV_DLL_ACT", {
        "none": DllAction.DISABLED, "hold": DllAction.HOLD, "return": DllAction.RETURN, "land": DllAction.LAND,
        "terminate": DllAction.TERMINATE, "disarm": DllAction.DISARM}),
    "failsafe.geofence_action": ("GF_ACTION", {
        "none": GeofenceAction.NONE, "warning": GeofenceAction.WARNING, "hold": GeofenceAction.HOLD,
        "return": GeofenceAction.RETURN, "land": GeofenceAction.LAND, "terminate": GeofenceAction.TERMINATE}),
}


def failsafe_policy(scenario: Scenario) -> PreflightPolicy:
    """The pre-flight policy of the scenario's [failsafe] table: the GCS sets each parameter to the
    scenario's value (the keys the file names even over a vehicle's own safe choice, the defaults
    only where the vehicle's value would not fail safe) and then refuses what would not fail safe."""
    values: dict[str, float] = {}
    exact = set()
    for key, (param, table) in FAILSAFE_PARAMETERS.items():
        if param == "COM_DL_LOSS_T" and key not in scenario.named:
            continue  # not a pre-flight parameter unless asked for (the vehicles' 10 s is PX4's)
        raw = scenario.values[key]
        values[param] = float(raw if table is None else table[raw])
        if key in scenario.named:
            exact.add(param)
    return PreflightPolicy(values=values, exact=frozenset(exact))


def _reference(scenario: Scenario) -> GeoPoint:
    v = scenario.values
    return GeoPoint(float(v["world.ref_lat_deg"]), float(v["world.ref_lon_deg"]), float(v["world.ref_alt_m"]))


class ScenarioClockSource:
    """The scenario's operator on the scenario's clock: its times (pulse times, start_s, ...)
    count from the moment the swarm starts, as on the kinematic backend, not from the GCS's
    start (bring-up takes tens of seconds). Idle until ``start(t0_s)``."""

    def __init__(self, source: Any) -> None:
        self.source = source
        self.name = getattr(source, "name", "operator")
        self.t0_s: float | None = None

    def start(self, t0_s: float) -> None:
        self.t0_s = t0_s

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        if self.t0_s is None:
            return ControllerPair.idle(t_s)
        scenario_t = t_s - self.t0_s
        return self.source.sample(scenario_t, dataclasses.replace(view, t_s=scenario_t))

    def close(self) -> None:
        self.source.close()


def _make_source(scenario: Scenario, record_path: Path | None = None) -> ScenarioClockSource | None:
    """The scenario's operator on the scenario's clock; with ``record_path`` its samples are
    recorded there (scenario time, as the kinematic backend records them: either backend replays it)."""
    from scenarios.kinematic import make_operator

    source = make_operator(scenario, record_path)
    return ScenarioClockSource(source) if source is not None else None


def run_sitl(scenario: Scenario, out_dir: Path, *, speed_factor: float = 1.0,
             progress: Callable[[float], None] | None = None, options: SitlOptions = SitlOptions(),
             record_path: Path | None = None) -> SitlResult:
    """Fly ``scenario`` on simulated vehicles; blocking (runs its own event loop). ``record_path``
    records the operator's controller samples (JSONL, scenario time; ``operator.kind = "replay"``)."""
    return asyncio.run(run_sitl_async(scenario, Path(out_dir), speed_factor=speed_factor, progress=progress,
                                      options=options, record_path=record_path))


async def run_sitl_async(scenario: Scenario, out_dir: Path, *, speed_factor: float = 1.0,
                         progress: Callable[[float], None] | None = None,
                         options: SitlOptions = SitlOptions(), record_path: Path | None = None) -> SitlResult:
    n = scenario.n_agents
    if n > 254:
        raise SitlBringUpError(f"vehicles.count = {n}: the sitl backend runs at most 254 vehicles (MAVLink sysids)")
    ref = _reference(scenario)
    out_dir.mkdir(parents=True, exist_ok=True)
    cores = max(1, len(os.sched_getaffinity(0)))
    clock = LockstepClock(speed_factor) if options.lockstep else None
    if clock is not None:
        await clock.start()
    spec = VehicleSpec(count=n, model=str(scenario.values["vehicles.model"]), speed_factor=speed_factor,
                       home=(ref.lat_deg, ref.lon_deg, ref.alt_m), spacing_m=float(scenario.values["vehicles.spacing_m"]),
                       port_offset=options.port_offset, processes=options.processes or min(n, cores),
                       signing_key_file=options.signing_key_file,
                       lockstep=clock.address if clock is not None else None)
    signing = SigningConfig.from_key_file(options.signing_key_file) if options.signing_key_file else None
    link_cfg = LinkConfig(port_offset=options.port_offset, tlog_dir=out_dir / "tlogs", signing=signing,
                          **options.link.config_kwargs())  # type: ignore[arg-type]
    loop_cfg = LoopConfig(seed=scenario.seed, log_path=(out_dir / "ticks.jsonl") if options.tick_log else None)
    gcfg = GcsConfig(link=link_cfg, loop=loop_cfg, reference=ref, speed_factor=speed_factor,
                     preflight=failsafe_policy(scenario), override_preflight=options.override_preflight)
    params = scenario.couzin
    recorder = make_recorder(scenario, n, keep_trajectories=n <= 512)
    # build the recorder's JIT kernels now, not on the first tick of the flight
    warm = MetricsRecorder(n_agents=2, environment=scenario.environment, link_radius_m=params.r_a, keep_trajectories=False)
    warm.record(0.0, np.array([[0.0, 0.0, -20.0], [3.0, 0.0, -20.0]]), np.array([[1.0, 0, 0], [1.0, 0, 0]]),
                np.ones(2, dtype=bool), np.zeros(3), 0.0, autonomy_share=1.0)
    warm.summary(steps=1, duration_s=0.1)
    source = _make_source(scenario, record_path)
    bring_up: dict[str, str] = {}
    vehicles = VehiclesProcess(spec, ready_timeout_s=max(30.0, 2.0 * n), stderr_path=out_dir / "vehicles.log")
    try:
        try:
            await vehicles.start()
        except VehicleLaunchError as exc:
            raise SitlBringUpError(str(exc)) from exc
        gcs = Gcs.open(gcfg, params=params, environment=scenario.environment, tuning=scenario.tuning, source=source,
                       clock=clock)
        async with gcs:
            metrics = await _fly(gcs, scenario, recorder, bring_up, progress, options, vehicles, speed_factor)
    finally:
        await vehicles.stop()
        if clock is not None:
            await clock.close()
        if source is not None:
            source.close()
    return SitlResult(metrics=metrics, recorder=recorder, bring_up=bring_up)


async def _fly(gcs: Gcs, scenario: Scenario, recorder: MetricsRecorder, bring_up: dict[str, str],
               progress: Callable[[float], None] | None, options: SitlOptions, vehicles: VehiclesProcess,
               speed_factor: float) -> dict[str, Any]:
    n = scenario.n_agents
    clock = gcs.clock
    wall0 = time.monotonic()
    try:
        await gcs.wait_for_vehicles(n, timeout_s=30.0)
    except TimeoutError as exc:
        raise SitlBringUpError(f"fleet not heard and aligned: {exc}") from None
    sysids = [int(s) for s in gcs.fleet().sysid]
    dup = [int(s) for s, d in zip(gcs.fleet().sysid, gcs.fleet().duplicate, strict=True) if d]
    if dup:
        raise SitlBringUpError(f"duplicate sysids {dup}: refusing to command them")

    async def step(name: str, coro: Any) -> None:
        result = await coro
        bring_up[name] = result.describe()
        if not result.ok:
            with contextlib.suppress(Exception):
                await gcs.land_all()
            raise SitlBringUpError(f"bring-up failed at {result.describe()}")

    spawn_alt = max(2.5, -float(scenario.spawn_center_ned[2]))
    sep = options.takeoff_separation_m
    base_alt = max(2.5, spawn_alt - sep * (n - 1) / 2.0)
    await step("arm", gcs.arm_all(sysids))
    if gcs.preflight.override and gcs.preflight.refused(sysids):  # --override-preflight: said in swarmgcs.log
        log.warning("pre-flight refusal overridden (--override-preflight): %s", gcs.preflight.describe(sysids))
    await step("takeoff", gcs.takeoff_all(base_alt, separation_m=sep, sysids=sysids,
                                          timeout_s=options.bring_up_timeout_s))
    # record every tick from the moment the swarm starts
    t_start: list[float] = []
    sent_before = [0]

    def on_tick(snap: LoopSnapshot, out: TickOutput | None) -> None:
        if not t_start or not snap.swarm_running:
            return
        fleet = snap.fleet
        vel = np.nan_to_num(fleet.vel_ned)
        speed = np.linalg.norm(vel, axis=1, keepdims=True)
        heading = np.where(speed > 0.3, vel / np.maximum(speed, 1e-9), snap.heading_ned)
        pos = np.nan_to_num(fleet.pos_ned)
        active = snap.members
        u_mean = snap.u_ned[active].mean(axis=0) if active.any() else np.zeros(3)
        pair = gcs.loop.last_pair
        engaged = (bool(pair and pair.left.active_weight > 0), bool(pair and pair.right.active_weight > 0))
        detail = None
        if out is not None:
            detail = StepDetail(_pad(out.desired_ned, n), _pad(out.alpha_u_ned, n),
                                None if out.bound is None else _pad_b(out.bound, n),
                                None if out.zone_counts is None else _pad(out.zone_counts, n),
                                None if out.turn_cos is None else _pad(out.turn_cos[:, None], n)[:, 0])
        recorder.record(snap.t_s - t_start[0], _pad(pos, n), _pad(heading, n), _pad_b(active, n), u_mean,
                        gcs.tuning.alpha, engaged, attitude_rpy_rad=_pad(np.nan_to_num(fleet.attitude_rpy_rad), n),
                        autonomy_share=snap.autonomy_share, detail=detail)
        if progress is not None and snap.tick % 16 == 0:
            progress(snap.t_s - t_start[0])

    gcs.loop.tick_listeners.append(on_tick)
    gcs.loop.preset_headings(_initial_headings(scenario, sysids))
    events_from = gcs.link.events_total
    sent_before[0] = gcs.link.setpoints_sent
    t_start.append(clock.now())
    if isinstance(gcs.loop.source, ScenarioClockSource):
        gcs.loop.source.start(t_start[0])
    await step("offboard", gcs.start_swarm(sysids))
    t_swarm = clock.now()
    sent_swarm0 = gcs.link.setpoints_sent
    late0 = gcs.loop.late_ticks
    cost0 = (time.monotonic(), time.process_time(), vehicles.cpu_s())
    await clock.sleep_until(t_start[0] + scenario.duration_s)
    t_end = clock.now()
    sent_swarm1 = gcs.link.setpoints_sent
    cost1 = (time.monotonic(), time.process_time(), vehicles.cpu_s())
    late_swarm = gcs.loop.late_ticks - late0
    gcs.loop.tick_listeners.remove(on_tick)
    events, _ = gcs.link.events(events_from)
    lost = sorted({e.sysid for e in events if e.kind == EventKind.LOST})
    dropouts = [e for e in events if e.kind == EventKind.OFFBOARD_LOST]
    landed = await gcs.land_all(sysids, wait=True, timeout_s=max(120.0, 4.0 * spawn_alt))
    bring_up["land"] = landed.describe()
    fleet = gcs.fleet()
    swarm_s = max(1e-9, t_end - t_swarm)
    rate = (sent_swarm1 - sent_swarm0) / swarm_s / max(1, len(sysids))
    recorder_steps = len(recorder.rows)
    if recorder_steps == 0:
        raise SitlBringUpError("no tick was recorded while the swarm flew")
    metrics = recorder.summary(steps=recorder_steps, duration_s=t_end - t_start[0])
    metrics.update({
        "vehicles_lost": len(lost),
        "vehicles_lost_sysids": lost,
        "offboard_dropouts": len(dropouts),
        "setpoint_rate_hz": round(rate, 3),
        "setpoint_rate_target_hz": gcs.link.config.offboard_rate_hz,
        "landed_all": bool(landed.ok),
        "disarmed_all": bool(not fleet.armed.any()),
        "speed_factor": speed_factor,
        "lockstep": isinstance(clock, LockstepClock),
        "loop_late_ticks": gcs.loop.late_ticks,
        "loop_late_ticks_swarm": late_swarm,
        # while the swarm flew: simulated seconds per wall second, and CPU seconds per simulated
        # second of this (GCS) process and of the vehicle processes (what decides the factor a
        # machine can hold: about cores / (gcs + vehicles))
        "speed_factor_achieved": round(swarm_s / max(1e-9, cost1[0] - cost0[0]), 3),
        "cpu_s_per_sim_s_gcs": round((cost1[1] - cost0[1]) / swarm_s, 4),
        "cpu_s_per_sim_s_vehicles": round((cost1[2] - cost0[2]) / swarm_s, 4),
        "tick_compute_ms_median": round(1e3 * float(np.median(gcs.loop.tick_costs.recent()[0])), 3),
        "bring_up": dict(bring_up),
        # the pre-flight check's verdicts; "override" True: --override-preflight started vehicles it refused
        "preflight": {"override": gcs.preflight.override, "describe": gcs.preflight.describe(sysids),
                      "refused": {str(v.sysid): v.reason for v in gcs.preflight.refused(sysids)},
                      "changed": {str(v.sysid): list(v.changed) for v in gcs.preflight.verdicts if v.changed}},
        "bring_up_wall_s": round(time.monotonic() - wall0, 3),
        "tlogs": "tlogs/",
    })
    if not math.isfinite(metrics.get("setpoint_rate_hz", 0.0)):
        metrics["setpoint_rate_hz"] = None
    return metrics


def _initial_headings(scenario: Scenario, sysids: list[int]) -> dict[int, np.ndarray]:
    """Model headings to start from, drawn as the kinematic backend draws them: random unless
    ``spawn.heading_ned`` is set (then that, spread by ``spawn.heading_spread_deg``)."""
    rng = np.random.default_rng(scenario.seed + 7919)
    n = len(sysids)
    base_cfg = scenario.values["spawn.heading_ned"]
    if base_cfg is None:
        heading = rng.normal(size=(n, 3))
    else:
        base = np.array(base_cfg, dtype=float)
        base = base / np.linalg.norm(base) if np.linalg.norm(base) > 0 else np.array([1.0, 0.0, 0.0])
        spread = np.radians(scenario.values["spawn.heading_spread_deg"])
        heading = base + np.tan(min(spread, 1.5)) * rng.normal(size=(n, 3)) / np.sqrt(3)
    heading[np.linalg.norm(heading, axis=1) < 1e-9] = [1.0, 0.0, 0.0]
    return {s: heading[k] for k, s in enumerate(sysids)}


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    """Arrays by slot padded to ``n`` rows (vehicles never heard stay at zero, inactive)."""
    if len(a) >= n:
        return a[:n]
    return np.vstack([a, np.zeros((n - len(a), a.shape[1]))])


def _pad_b(a: np.ndarray, n: int) -> np.ndarray:
    if len(a) >= n:
        return a[:n]
    return np.concatenate([a, np.zeros(n - len(a), dtype=bool)])
