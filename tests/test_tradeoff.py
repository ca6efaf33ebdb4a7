"""The trade-off study: Pareto fronts and the cost to reach an error."""

import math

import pytest

from cavitybench.studies.tradeoff import cost_to_reach, pareto_front


def test_pareto_front_and_cost_to_reach():
    pts = [(1.0, 0.1), (2.0, 0.2), (3.0, 0.01), (4.0, 0.01), (0.5, 0.5)]
    assert pareto_front(pts) == [(0.5, 0.5), (1.0, 0.1), (3.0, 0.01)]
    path = [(1.0, 0.1), (10.0, 0.001)]
    cost, how = cost_to_reach(path, 0.01)  # log-log midway: error 0.01 at cost sqrt(10)
    assert how == "interpolated" and cost == pytest.approx(math.sqrt(10))
    assert cost_to_reach(path, 0.5) == (1.0, "coarsest run")
    assert cost_to_reach(path, 1e-4) == (None, "not reached")
    # a lucky coarse run does not count: the target is reached for good only at the end
    lucky = [(1.0, 0.001), (2.0, 0.05), (4.0, 0.005)]
    cost, how = cost_to_reach(lucky, 0.01)
    assert how == "interpolated" and 2.0 < cost < 4.0
