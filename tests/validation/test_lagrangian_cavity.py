"""Lagrangian ISPH on the cavity at 80 x 80 (issue 5, rung 5; slow tier: 15-20 min per Ra on
this machine).

Targets: hot-wall mean Nu within 2 % of the primary reference, u_max and v_max within 3 %,
hot and cold wall within 1 % of each other. Ra = 1e6 on 40^2 must run stably (its error is
recorded, not asserted).
"""

import pytest

from cavitybench.analysis import literature
from cavitybench.api.metrics import compute_metrics
from cavitybench.api.scene import load_scene
from cavitybench.harness.runner import Case, solve_case

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("preset", ["dvd-1e3", "dvd-1e4", "dvd-1e5"])
def test_cavity_at_80(preset):
    scene = load_scene(preset)
    sol, _ = solve_case(Case("lagrangian-isph", scene, 80))
    assert sol.status.value == "converged", sol.run.reason
    m = compute_metrics(sol)
    for q, tol in (("nu_hot_mean", 0.02), ("u_max", 0.03), ("v_max", 0.03)):
        ref = literature.primary(scene.ra, q)
        assert abs(m[q] / ref.value - 1) <= tol, (q, m[q], ref.value)
    assert abs(sol.nu_hot_mean / sol.nu_cold_mean - 1) <= 0.01


def test_ra_1e6_runs_stably_at_40():
    sol, _ = solve_case(Case("lagrangian-isph", load_scene("dvd-1e6"), 40))
    assert sol.status.value == "converged", sol.run.reason
