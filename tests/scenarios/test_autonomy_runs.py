"""Autonomy metrics through the kinematic runner: a driven swarm reads as driven."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.config import scenario_from_mapping
from scenarios.kinematic import run_kinematic
from gcs.loop.metrics import TIMESERIES_COLUMNS

PULSE = {"kind": "pulse", "times_s": [15.0], "amplitudes_m": [8.0], "widths_s": [8.0], "axis": "east",
         "follow": 1.0}  # the plane rides on the centroid: a constant push


def short(alpha: float | None):
    """30 s, 16 agents; the pulse operator at ``alpha`` (None: no operator at all)."""
    table = {"run": {"duration_s": 30.0, "seed": 2}, "vehicles": {"count": 16}, "swarm": {"dr_o": 1.0, "dr_a": 14.0}}
    if alpha is not None:
        table |= {"operator": PULSE, "influence": {"alpha": alpha}}
    return scenario_from_mapping(table)


def column(ts: np.ndarray, name: str) -> np.ndarray:
    return ts[:, TIMESERIES_COLUMNS.index(name)]


def test_a_pulse_at_alpha_5_drives_the_swarm_and_alpha_0_leaves_it_alone():
    free = run_kinematic(short(None))
    driven = run_kinematic(short(5.0))
    calm = run_kinematic(short(0.0))
    pos_free = free.recorder.trajectories()["pos_ned"]

    # alpha = 0 takes no control: the swarm flies exactly as with no operator, to the bit
    np.testing.assert_array_equal(calm.recorder.trajectories()["pos_ned"], pos_free)
    c = calm.metrics
    assert c["influence_active_fraction"] == 0.0 and c["autonomy_share_during"] is None
    assert c["autonomy_share_mean"] == pytest.approx(1.0) and c["local_order_during"] is None
    assert c["n_groups_max"] >= 1 and c["n_groups_link_radius_m"] == pytest.approx(16.0)

    # alpha = 5: the same swarm until the influence starts, another one after it
    ts = driven.recorder.timeseries()
    influenced = column(ts, "influenced") > 0
    first = int(np.flatnonzero(influenced)[0])
    pos = driven.recorder.trajectories()["pos_ned"]
    np.testing.assert_array_equal(pos[:first], pos_free[:first])
    assert np.linalg.norm(pos[-1] - pos_free[-1], axis=1).mean() > 5.0  # pushed metres away
    m = driven.metrics
    assert m["autonomy_share_during"] < 0.2  # |alpha u| >> |d| = 1
    share = column(ts, "autonomy_share")
    assert (share[~influenced] == 1.0).all() and share[influenced].max() < 1.0

    # the phase figures are what their names say: means over the phases of the time series
    t = column(ts, "t")
    assert 0.0 <= m["settled_at_s"] < t[first]
    before = (t >= m["settled_at_s"]) & ~influenced & (np.arange(len(t)) < first)
    for name in ("local_order", "m_group", "p_group"):  # (ticks without a value left out)
        assert m[f"{name}_before"] == pytest.approx(np.nanmean(column(ts, name)[before])), name
        assert m[f"{name}_during"] == pytest.approx(np.nanmean(column(ts, name)[influenced])), name
    # driven along the pulse axis: aligned (the mean includes the turn) and more ordered locally
    assert m["p_group_during"] > 0.75 and m["local_order_during"] > m["local_order_before"] + 0.1
    # the spacing changed under the push, within the KS statistic's range
    assert 0.05 < m["nn_ks_during"] <= 1.0
