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
from cavitybench.harness.runner import Case, companion_cases, run_case, solve_case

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


def test_a_started_companion_ends_where_one_from_rest_does():
    """Issue 30: at Ra = 1e6 the 30^2 companion started from a 40^2 run's fields is steady at
    t = 0.1, at under 0.2 of the run's work (from rest: t = 0.225, 0.33), and gives the run's
    bar that the companion from rest gives, within a quarter of it.

    A quarter, not the runs' batch-means bars: those hold one realisation's noise over its
    averaged span, and undercount the spread between realisations. On 24 December 2026
    u_max had a standard deviation of 0.21 over four started realisations and 0.27 over
    three from rest, against a bar of 0.23 (3.18 standard errors) on the first from rest,
    and this pair differs by 0.49. Nu then: started 8.127-8.216, from rest 8.149-8.180, for
    runs at 8.375-8.389."""
    scene = load_scene("dvd-1e6")
    fine = Case("lagrangian-isph", scene, 40)
    run = solve_case(fine)[0]
    started = companion_cases(fine, run.fields)[1]  # h x 2 (20^2) diverges at this Ra
    assert started.resolution == 30 and started.start == fine.key
    a, b = run_case(started, estimate=None)[0], run_case(Case(fine.solver_name, scene, 30),
                                                         estimate=None)[0]
    assert a["status"] == b["status"] == "converged"
    assert a["t_final"] == pytest.approx(0.1, abs=1e-3) and b["t_final"] > 0.2
    assert a["unknowns"] * a["steps"] < 0.2 * run.unknowns * run.run.steps
    m = compute_metrics(run)
    for q in ("nu_hot_mean", "u_max", "v_max"):
        assert abs(a[q] - b[q]) <= 0.25 * abs(m[q] - b[q]), (q, a[q], b[q], m[q])
