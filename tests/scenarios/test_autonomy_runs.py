"""Autonomy metrics through the kinematic runner: a driven swarm reads as driven."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.config import scenario_from_mapping
from scenarios.kinematic import run_kinematic
from gcs.loop.metrics import TIMESERIES_COLUMNS


def short(alpha: float):
    return scenario_from_mapping({
        "run": {"duration_s": 30.0, "seed": 2}, "vehicles": {"count": 16},
        "swarm": {"dr_o": 1.0, "dr_a": 14.0},
        "operator": {"kind": "pulse", "times_s": [15.0], "amplitudes_m": [8.0], "widths_s": [8.0], "axis": "east"},
        "influence": {"alpha": alpha},
    })


def test_a_pulse_at_alpha_5_drives_the_swarm_and_alpha_0_leaves_it_alone():
    driven = run_kinematic(short(5.0))
    m = driven.metrics
    assert m["autonomy_share_during"] < 0.2  # |alpha u| >> |d| = 1
    ts = driven.recorder.timeseries()
    share = ts[:, TIMESERIES_COLUMNS.index("autonomy_share")]
    influenced = ts[:, TIMESERIES_COLUMNS.index("influenced")] > 0
    assert influenced.any() and (share[~influenced] == 1.0).all()
    assert m["p_group_during"] > 0.75  # turned along the pulse axis (the mean includes the turn)
    for key in ("nn_ks_during", "local_order_before", "local_order_during", "m_group_before", "settled_at_s"):
        assert m[key] is not None, key
    assert 0.0 <= m["nn_ks_during"] <= 1.0
    calm = run_kinematic(short(0.0)).metrics
    assert calm["autonomy_share_during"] is None and calm["influence_active_fraction"] == 0.0
    assert calm["autonomy_share_mean"] == pytest.approx(1.0)
    assert calm["n_groups_max"] >= 1 and calm["n_groups_link_radius_m"] == pytest.approx(16.0)
    assert np.isfinite(calm["local_order_before"])
