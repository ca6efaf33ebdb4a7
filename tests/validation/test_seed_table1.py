"""The seed's Table 1 at 81 x 81 (slow tier: `pytest -m slow tests/validation`, ~6 minutes).

Targets (issue 3): Nu_m, u_max, v_max within 1 % of the seed's "Present work" column, Nu_max and
Nu_min within 2 %, each location on the same node or the next one; one setting of every open
choice for all four Ra (the solver's defaults). Nodal values are compared, as the seed reports
them. Known misses are strict xfails: if one starts passing, the test says so.
"""

import pytest

from cavitybench.analysis import literature
from cavitybench.api.scene import Scene
from cavitybench.harness.runner import Case, solve_case

pytestmark = pytest.mark.slow

SEED = "Danis2013_grid_ISPH_81x81"
TOLERANCE = {"nu_hot_mean": 0.01, "u_max": 0.01, "v_max": 0.01, "nu_max": 0.02, "nu_min": 0.02}
LOCATION = {"nu_max": "y", "nu_min": "y", "u_max": "y", "v_max": "x"}
# measured misses (closing note of session 1): our value is closer to the high-accuracy
# references than the seed's in each case
KNOWN_MISSES = {(1e4, "v_max"), (1e5, "v_max"), (1e6, "v_max"), (1e6, "nu_min")}

_cache = {}


def metrics_at(ra):
    if ra not in _cache:
        from cavitybench.api.metrics import compute_metrics

        sol, _ = solve_case(Case("grid-isph", Scene(ra=ra), 81, {"steady_method": "march"}))
        _cache[ra] = compute_metrics(sol)
    return _cache[ra]


CASES = [pytest.param(ra, q, marks=pytest.mark.xfail(strict=True, reason="measured miss"))
         if (ra, q) in KNOWN_MISSES else (ra, q)
         for ra in (1e3, 1e4, 1e5, 1e6) for q in TOLERANCE]


@pytest.mark.parametrize("ra,quantity", CASES)
def test_seed_table1_value(ra, quantity):
    seed = literature.get(SEED, ra, quantity)
    m = metrics_at(ra)
    ours = m[quantity] if quantity == "nu_hot_mean" else m[f"{quantity}_node"]
    assert abs(ours / seed.value - 1) <= TOLERANCE[quantity]


@pytest.mark.parametrize("ra", [1e3, 1e4, 1e5, 1e6])
@pytest.mark.parametrize("quantity", list(LOCATION))
def test_seed_table1_location_same_or_next_node(ra, quantity):
    seed = literature.get(SEED, ra, quantity)
    coord = LOCATION[quantity]
    ours = metrics_at(ra)[f"{quantity}_{coord}_node"]
    assert abs(ours - seed.location[coord]) <= 1 / 80 + 1e-9
