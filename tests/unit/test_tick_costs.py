"""The loop's tick costs stay bounded however long it runs, and say so when asked for too much."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.loop.tick_costs import TickCosts


def test_a_ring_of_the_last_ticks_and_totals_over_all() -> None:
    costs = TickCosts(capacity=8)
    for k in range(20):
        costs.add(k * 1e-3, k * 1e-4)
    assert costs.count == 20 and len(costs) == 8 and costs._wall.size == 8  # bounded, whatever the count
    wall, cpu = costs.recent()
    np.testing.assert_allclose(wall, np.arange(12, 20) * 1e-3)
    np.testing.assert_allclose(cpu, np.arange(12, 20) * 1e-4)
    np.testing.assert_allclose(costs.since(17)[0], [17e-3, 18e-3, 19e-3])
    assert costs.since(20)[0].size == 0
    assert costs.total_wall_s == pytest.approx(sum(range(20)) * 1e-3) and costs.max_wall_s == pytest.approx(19e-3)
    with pytest.raises(ValueError, match="only the last 8 of 20 are kept"):
        costs.since(11)
    with pytest.raises(ValueError, match="not between 0 and 20"):
        costs.since(21)
