"""Issue 20, item 6: the failsafe policy as scenario keys ([failsafe], docs/scenarios.md) and
``swarmgcs run --backend sitl --override-preflight``. The keys become PX4 parameters the GCS sets
before the swarm starts (COM_OF_LOSS_T, COM_OBL_RC_ACT, COM_DL_LOSS_T, NAV_DLL_ACT, GF_ACTION,
all implemented by our vehicles: docs/vehicles.md "Failsafes"); a choice that would not fail safe
is refused by the pre-flight check unless overridden."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from scenarios.config import ScenarioError, load_scenario
from scenarios.run import execute
from scenarios.sitl import SitlBringUpError, SitlOptions, failsafe_policy

ROOT = Path(__file__).resolve().parents[2]


def test_failsafe_keys_map_to_px4_parameters_and_named_ones_are_exact() -> None:
    default = failsafe_policy(load_scenario(ROOT / "scenarios" / "milling.toml"))
    assert dict(default.values) == {"COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 5.0, "NAV_DLL_ACT": 1.0, "GF_ACTION": 2.0}
    assert default.exact == frozenset()  # defaults: an operator's own safe choice on the vehicle is kept
    sc = load_scenario(ROOT / "scenarios" / "milling.toml", {
        "failsafe.offboard_loss_action": "land", "failsafe.datalink_loss_action": "return",
        "failsafe.datalink_loss_timeout_s": 20, "failsafe.geofence_action": "terminate",
        "failsafe.offboard_loss_timeout_s": 0.5})
    policy = failsafe_policy(sc)
    assert dict(policy.values) == {"COM_OF_LOSS_T": 0.5, "COM_OBL_RC_ACT": 4.0, "COM_DL_LOSS_T": 20.0,
                                   "NAV_DLL_ACT": 2.0, "GF_ACTION": 4.0}
    assert policy.exact == frozenset(policy.values)


@pytest.mark.parametrize("key, value, why", [
    ("failsafe.datalink_loss_action", "rtl", "expected one of"),
    ("failsafe.offboard_loss_action", "position", "expected one of"),  # needs RC: not offered
    ("failsafe.datalink_loss_timeout_s", 2, "in [5, 300]"),
    ("failsafe.offboard_loss_timeout_s", 0.0, "in (0, 60]"),
])
def test_bad_failsafe_values_are_one_line_errors(key: str, value, why: str) -> None:
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")) as err:
        load_scenario(ROOT / "scenarios" / "milling.toml", {key: value})
    assert why in str(err.value) and "\n" not in str(err.value)


def test_override_preflight_needs_the_sitl_backend() -> None:
    r = subprocess.run([sys.executable, "-m", "apps.cli", "run", "milling", "--override-preflight", "--quiet"],
                       capture_output=True, text=True, timeout=60, check=False)
    assert r.returncode == 2 and "--override-preflight" in r.stderr and r.stderr.count("\n") == 1


@pytest.mark.slow
def test_sitl_refuses_a_scenario_that_would_not_fail_safe_unless_overridden(tmp_path: Path, port_offset: int) -> None:
    overrides = {"vehicles.model": "point", "vehicles.count": 2, "run.duration_s": 3.0, "spawn.center_ned": [0, 0, -4],
                 "failsafe.datalink_loss_action": "none", "failsafe.geofence_action": "return"}
    with pytest.raises(SitlBringUpError, match="NAV_DLL_ACT=0"):
        execute(ROOT / "scenarios" / "milling.toml", backend="sitl", out_dir=tmp_path / "refused",
                overrides=overrides, speed_factor=5.0, quiet=True, plots=False,
                sitl_options=SitlOptions(port_offset=port_offset))
    out = tmp_path / "overridden"
    execute(ROOT / "scenarios" / "milling.toml", backend="sitl", out_dir=out, overrides=overrides, speed_factor=5.0,
            quiet=True, plots=False, sitl_options=SitlOptions(port_offset=port_offset, override_preflight=True))
    m = json.loads((out / "metrics.json").read_text())
    pre = m["preflight"]
    assert pre["override"] is True and m["landed_all"], m
    assert "pre-flight refusal overridden" in (out / "swarmgcs.log").read_text()
    assert set(pre["refused"]) == {"1", "2"} and all("NAV_DLL_ACT=0" in r for r in pre["refused"].values())
    # the scenario's own GF_ACTION (return) was set over the vehicles' default hold
    assert all(any(c.startswith("GF_ACTION 2->3") for c in ch) for ch in pre["changed"].values()), pre["changed"]
