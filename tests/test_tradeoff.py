"""The trade-off study: Pareto fronts and the cost to reach an error."""

import math

import pytest

from cavitybench.api.metrics import HEADLINE as METRICS
from cavitybench.studies.tradeoff import _median_rows, cost_to_reach, pareto_front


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


def _repeat(value, disc_u, wall):
    return {"solver": "lagrangian-isph", "ra": 1e5, "resolution": 20, "status": "converged",
            "wall_s": wall, "solve_s": wall, "setup_s": 0.0, "cpu_s": wall,
            "process_cpu_s": wall, "peak_memory_mb": 100.0, "key": f"k{value}",
            **{m: value for _, m in METRICS},
            "uncertainty": {m: 0.5 for _, m in METRICS},
            "discretisation": {"status": "estimated", "u": {m: disc_u for _, m in METRICS}}}


def test_seeded_repeats_bar_is_their_noise_and_the_grids_error_together():
    """Repeats 1, 2, 3: the mean 2 with k s/sqrt(n) = 4.303 x 1/sqrt(3), and the largest of
    the repeats' discretisation parts (0.3, 0.4, 0.2) in quadrature; one run alone keeps its
    own bar."""
    rec, = _median_rows([_repeat(1.0, 0.3, 3.0), _repeat(2.0, 0.4, 1.0),
                         _repeat(3.0, 0.2, 2.0)])
    noise = 4.302653 / math.sqrt(3)
    assert rec["nu_hot_mean"] == pytest.approx(2.0)
    assert rec["u_nu_hot_mean"] == pytest.approx(math.hypot(noise, 0.4), rel=1e-6)
    assert rec["wall_s"] == 2.0 and rec["repeats"] == 3
    alone, = _median_rows([_repeat(1.0, 0.3, 3.0)])
    assert alone["u_nu_hot_mean"] == 0.5
