"""Pre-flight check and the geofence upload: the pure verdicts, then the GCS against our vehicles
over loopback UDP (in-process point-model fleet on offset ports)."""

from __future__ import annotations

import asyncio
import math

import numpy as np
import pytest
from loop_helpers import MILLING, REF, TUNING, gcs_config

from gcs.link import mission
from gcs.loop import Gcs, PreflightPolicy
from gcs.loop.preflight import FAILSAFE_PARAMS, FenceStatus, evaluate
from gcs.types import Environment
from px4_contract import PARAMS_BY_NAME, FlightMode
from px4_contract.mavlink_enums import MavMissionType
from vehicles.fleet import Fleet as VehicleFleet
from vehicles.fleet import FleetConfig

SPEED = 4.0
FENCED = Environment(ground=True, min_separation_m=0.5, geofence_min_ned=np.array([-20.0, -20.0, -15.0]),
                     geofence_max_ned=np.array([20.0, 20.0, 1.0]))
GOOD = {"COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 5, "NAV_DLL_ACT": 1, "GF_ACTION": 2}


# ------------------------------------------------------------------ pure verdicts
def test_px4s_defaults_would_not_fail_safe_on_data_link_loss() -> None:
    defaults = {n: PARAMS_BY_NAME[n].default for n in FAILSAFE_PARAMS}
    assert defaults["NAV_DLL_ACT"] == 0  # PX4's default: no action
    v = evaluate(1, defaults, PreflightPolicy())
    assert not v.ok and v.reason.startswith("COM_OBL_RC_ACT=0 (POSITION) on offboard loss needs an RC")
    assert "; NAV_DLL_ACT=0: no action on data-link loss (PX4's default)" in v.reason


@pytest.mark.parametrize(("change", "starts"), [
    ({}, ""), ({"COM_OF_LOSS_T": 5.0}, "COM_OF_LOSS_T=5"), ({"COM_OF_LOSS_T": 0.0}, "COM_OF_LOSS_T=0"),
    ({"COM_OBL_RC_ACT": 2}, "COM_OBL_RC_ACT=2 (MANUAL)"), ({"COM_OBL_RC_ACT": 6}, "COM_OBL_RC_ACT=6 (TERMINATE)"),
    ({"NAV_DLL_ACT": 5}, "NAV_DLL_ACT=5: TERMINATE"), ({"NAV_DLL_ACT": 0}, "NAV_DLL_ACT=0: no action"), ({"GF_ACTION": 1}, "GF_ACTION=1 (WARNING)"),
    ({"GF_ACTION": 4}, "GF_ACTION=4 (TERMINATE)"), ({"NAV_DLL_ACT": None}, "NAV_DLL_ACT not read"),
    ({"COM_OF_LOSS_T": math.nan}, "COM_OF_LOSS_T not read")])
def test_each_unsafe_value_is_named_in_one_line(change, starts) -> None:
    v = evaluate(3, GOOD | change, PreflightPolicy(), FenceStatus.UPLOADED)
    assert v.ok == (starts == "") and v.reason.startswith(starts) and "\n" not in v.reason
    assert dict(v.values).keys() == set(FAILSAFE_PARAMS)


def test_the_fence_counts_only_when_the_scenario_has_one() -> None:
    no_fence_action = GOOD | {"GF_ACTION": 0}
    assert evaluate(1, no_fence_action, PreflightPolicy(), FenceStatus.NOT_REQUIRED).ok
    assert not evaluate(1, no_fence_action, PreflightPolicy(), FenceStatus.UPLOADED).ok
    failed = evaluate(1, GOOD, PreflightPolicy(), FenceStatus.FAILED)
    assert not failed.ok and "no fence of its own" in failed.reason


def test_policy_rejects_unknown_parameters() -> None:
    with pytest.raises(ValueError, match="MPC_XY_VEL_MAX"):
        PreflightPolicy(values={"MPC_XY_VEL_MAX": 3.0})


def test_fence_box_items_go_round_the_box() -> None:
    items = mission.fence_box_items(np.array([-20.0, -10.0, -5.0]), np.array([20.0, 10.0, 1.0]), REF)
    assert [i.command for i in items] == [5001] * 4 and all(i.param1 == 4 for i in items)
    lat = [i.x * 1e-7 for i in items]
    lon = [i.y * 1e-7 for i in items]
    assert lat[0] < REF.lat_deg < lat[1] and lon[1] < REF.lon_deg < lon[2]
    assert abs((lat[1] - lat[0]) * 111_195.0 - 40.0) < 0.1


# ------------------------------------------------------------------ against our vehicles
async def _fly(off: int, environment: Environment, policy: PreflightPolicy | None, n: int = 2, **overrides: float):
    fleet = VehicleFleet(FleetConfig(count=n, model="point", speed_factor=SPEED, port_offset=off,
                                     home=_home(), param_overrides=overrides))
    await fleet.start()
    cfg = gcs_config(off, SPEED)
    cfg = type(cfg)(link=cfg.link, loop=cfg.loop, reference=cfg.reference, speed_factor=cfg.speed_factor,
                    preflight=policy)
    gcs = Gcs.open(cfg, params=MILLING, environment=environment, tuning=TUNING)
    await gcs.start()
    await gcs.wait_for_vehicles(n, timeout_s=20.0)
    return fleet, gcs


def _home():
    from px4_contract import Home
    return Home(REF.lat_deg, REF.lon_deg, REF.alt_m)


async def test_preflight_sets_the_failsafes_and_fences_every_vehicle_before_take_off(port_offset) -> None:
    fleet, gcs = await _fly(port_offset, FENCED, PreflightPolicy())
    try:
        report = await gcs.preflight_all()
        assert [v.ok for v in report.verdicts] == [True, True], report.describe()
        for verdict in report.verdicts:
            assert verdict.fence == FenceStatus.UPLOADED and "NAV_DLL_ACT 0->1" in verdict.changed
            assert verdict.value("NAV_DLL_ACT") == 1
        for v in fleet.vehicles:
            assert v.params["NAV_DLL_ACT"] == 1 and v.params["COM_OBL_RC_ACT"] == 5
            assert v.commander.fence is not None and len(v.commander.fence.polygons) == 1
            assert abs(v.params["GF_MAX_VER_DIST"] - 15.0) < 0.1  # the box's top above home
        items = await mission.download(gcs.link, 1, MavMissionType.FENCE)
        assert len(items) == 4 and all(i.command == 5001 for i in items)
        tick0 = gcs.snapshot().tick
        async with asyncio.timeout(5.0):
            async for snap in gcs.snapshots():  # the next tick's snapshot carries the verdicts
                if snap.tick > tick0:
                    break
        assert snap.preflight is not None and [v.sysid for v in snap.preflight.verdicts] == [1, 2]
        assert (await gcs.arm_all()).ok and (await gcs.takeoff_all(5.0)).ok
        assert (await gcs.start_swarm()).ok
        await gcs.land_all()
    finally:
        await gcs.close()
        await fleet.stop()


async def test_the_swarm_is_refused_when_a_vehicle_would_not_fail_safe_until_overridden(port_offset) -> None:
    fleet, gcs = await _fly(port_offset, FENCED, PreflightPolicy(apply=False))
    try:
        assert (await gcs.arm_all()).ok
        assert (await gcs.takeoff_all(5.0)).ok  # check only: the vehicles keep PX4's defaults
        refused = await gcs.start_swarm()
        assert not refused.ok and {r.outcome for r in refused.rows} == {"preflight"}
        line = refused.describe()
        assert "NAV_DLL_ACT=0: no action on data-link loss" in line and "\n" not in line
        assert gcs.preflight.describe().startswith("preflight refused: sysid 1: COM_OBL_RC_ACT=0 (POSITION)")
        assert all(v.commander.mode != FlightMode.OFFBOARD for v in fleet.vehicles)
        assert fleet.vehicles[0].params["NAV_DLL_ACT"] == 0  # nothing was changed
        with pytest.raises(PermissionError, match="confirm=True"):
            await gcs.override_preflight(confirm=False)
        over = await gcs.override_preflight(confirm=True)
        assert [r.outcome for r in over.rows] == ["overridden", "overridden"]
        assert (await gcs.start_swarm()).ok
        assert all(v.commander.mode == FlightMode.OFFBOARD for v in fleet.vehicles)
        await gcs.land_all()
    finally:
        await gcs.close()
        await fleet.stop()


async def test_after_the_gcs_is_gone_a_vehicle_pushed_out_acts_on_its_own_fence(port_offset) -> None:
    """The GCS fences the vehicle and closes; a push beyond the fence (here straight into the
    commander's hold point, as a gust would push it: a DO_REPOSITION outside the fence is held
    where it is, as PX4's navigator holds it) meets the vehicle's own GF_ACTION."""
    policy = PreflightPolicy(values=dict(PreflightPolicy().values) | {"GF_ACTION": 3.0})
    fleet, gcs = await _fly(port_offset, FENCED, policy, n=1, GF_ACTION=0)  # 0 is unsafe: the policy's 3 goes in
    try:
        assert (await gcs.arm_all()).ok and (await gcs.takeoff_all(5.0)).ok
    finally:
        await gcs.close()
    try:
        v = fleet.vehicle(1)
        assert v.commander.fence is not None and v.params["GF_ACTION"] == 3
        pos = v.pos().copy()
        v.commander.enter_hold(np.array([pos[0], 40.0, pos[2]]), v.yaw())
        t0 = fleet.sim_t
        async with asyncio.timeout(30.0):
            while v.commander.mode != FlightMode.AUTO_RTL:
                await asyncio.sleep(0.05)  # polling the in-process vehicle, bounded
        # at up to 12 m/s, checked at 10 Hz and read here a little later: turned back near 20 m, not at 40 m
        assert 19.0 < v.pos()[1] < 25.0 and fleet.sim_t - t0 < 15.0, (v.pos(), fleet.sim_t - t0)
        assert "geofence: rtl" in v.commander.events
    finally:
        await fleet.stop()
