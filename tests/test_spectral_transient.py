"""The spectral solver's transient mode (issue 33): from the seed's initial state it reaches
the steady state its own Newton solve finds, and its history converges in the time step at
the order of its start-up."""

import math

import numpy as np
import pytest

from cavitybench.api.scene import Scene
from cavitybench.harness.runner import Case, run_case


def _transient(t_end, **options):
    scene = Scene(ra=1e4, mode="transient", t_end=t_end, history_interval=0.01,
                  outputs=("metrics", "history"))
    row, _, _ = run_case(Case("spectral", scene, 16, options), estimate=None)
    assert row["status"] == "converged", row["reason"]
    return row


def test_the_march_from_rest_reaches_the_newton_steady_state():
    steady, _, _ = run_case(Case("spectral", Scene(ra=1e4), 16), estimate=None)
    row = _transient(0.6)
    assert row["t_final"] == pytest.approx(0.6, rel=1e-12)
    # the slowest transient decays as exp(-t / 0.028) or so: at t = 0.6 it has gone
    for m in ("nu_hot_mean", "u_max", "v_max"):
        assert row[m] == pytest.approx(steady[m], rel=1e-8), m


def test_the_history_converges_at_second_order_in_the_time_step():
    """Nu(t = 0.05) at cfl 0.5, 0.25, 0.125: SBDF3 after an SBDF1 and an SBDF2 step, whose
    start-up error is second order (observed 1.83 and 2.04 from cfl 1, 0.5, 0.25, 0.125)."""
    nu = [_transient(0.05, cfl=c)["nu_hot_mean"] for c in (0.5, 0.25, 0.125)]
    order = math.log2(abs(nu[0] - nu[1]) / abs(nu[1] - nu[2]))
    assert 1.8 < order < 2.4, (nu, order)


def test_a_perturbed_start_leaves_the_steady_state_along_its_leading_mode():
    """start = perturbed: the Newton steady state plus its leading eigenvector; below the
    onset (Ra = 1e4) the perturbation decays back to that steady state."""
    steady, _, _ = run_case(Case("spectral", Scene(ra=1e4), 16), estimate=None)
    scene = Scene(ra=1e4, mode="transient", t_end=1.5, history_interval=0.01,
                  outputs=("metrics", "history"))
    row, sol, _ = run_case(Case("spectral", scene, 16, {"start": "perturbed",
                                                        "perturbation": 1e-2}), estimate=None)
    assert row["status"] == "converged", row["reason"]
    # it starts off the steady state (Nu 3.0 % from it, the side set by the seeded phase;
    # from rest it would be 1) and returns
    departure = sol.history.nu_hot / steady["nu_hot_mean"] - 1
    assert 0.01 < abs(departure[0]) < 0.1 and abs(departure[-1]) < 1e-10
    extra = row["run_extra"]
    assert extra["start"] == "perturbed" and extra["class"] in ("symmetric", "antisymmetric")
    assert extra["eigenvalue"][0] < 0  # stable: the mode decays, as exp(-15 t) here
    assert 0 <= extra["phase"] < 2 * math.pi
    assert row["nu_hot_mean"] == pytest.approx(steady["nu_hot_mean"], rel=1e-8)


@pytest.mark.slow
def test_the_limit_cycle_past_the_conducting_onset():
    """Ra = 2.15e6, conducting walls, degree 32 (its onset 2.108e6, reports/onset-spectral-
    conducting.md): from the steady state perturbed along its growing mode (3.54 + 1965.7i)
    the march settles on a limit cycle near that frequency (issue 33; about 6 min)."""
    scene = Scene(ra=2.15e6, horizontal_walls="conducting", mode="transient", t_end=4.0,
                  history_interval=1e-5, cycle_tol=1e-6, outputs=("metrics", "history", "cycle"))
    row, _, _ = run_case(Case("spectral", scene, 32, {"start": "perturbed"}), estimate=None)
    assert row["status"] == "converged" and row["reason"].startswith("periodic"), row["reason"]
    assert row["run_extra"]["eigenvalue"][0] > 0
    assert abs(row["cycle_frequency"] / row["run_extra"]["eigenvalue"][1] - 1) < 0.01
    assert row["uncertainty"]["cycle_frequency"] < 1e-5 * row["cycle_frequency"]
    assert row["cycle_amplitude"] > 0.1 and row["uncertainty"]["cycle_amplitude"] < 1e-5


def test_past_the_conducting_onset_the_march_grows_the_leading_mode():
    """Fast tier of the limit-cycle validation (issue 33): at Ra = 2.15e6, conducting walls,
    degree 24, the march from the perturbed steady state oscillates at the leading pair's
    frequency and its envelope grows at its rate, over the first ten periods (the slow test
    below and `cavitybench cycle` follow it to the limit cycle)."""
    scene = Scene(ra=2.15e6, horizontal_walls="conducting", mode="transient", t_end=0.032,
                  history_interval=1e-5, outputs=("metrics", "history"))
    row, sol, _ = run_case(Case("spectral", scene, 24, {"start": "perturbed",
                                                        "perturbation": 1e-4}), estimate=None)
    assert row["status"] == "converged", row["reason"]
    growth, omega = row["run_extra"]["eigenvalue"]
    assert growth > 0, "degree 24 past its onset at 2.15e6"
    t, nu = sol.history.t, sol.history.nu_hot
    # frequency: upward crossings of the mean, interpolated
    nu = nu - nu.mean()
    up = [t[i] - nu[i] * (t[i + 1] - t[i]) / (nu[i + 1] - nu[i])
          for i in range(len(t) - 1) if nu[i] < 0 <= nu[i + 1]]
    measured = 2 * math.pi / ((up[-1] - up[1]) / (len(up) - 2))
    assert measured == pytest.approx(abs(omega), rel=1e-4), (measured, omega)
    # envelope: the rms about its own mean over each whole period, its log fitted in t
    spans = [(t >= a) & (t < b) for a, b in zip(up[1:-1], up[2:])]
    amp = [np.std(nu[s]) for s in spans]
    mid = [t[s].mean() for s in spans]
    rate = np.polyfit(mid, np.log(amp), 1)[0]
    assert rate == pytest.approx(growth, rel=0.01), (rate, growth)


def test_the_perturbed_start_is_the_same_whatever_ran_before():
    """The start is a function of the run's key: neither the eigensolver's start vector nor
    the eigenvector's phase may depend on the eigenproblems solved before in the process
    (ARPACK's own start vector comes from a generator that lives on in it)."""
    scene = Scene(ra=1e4, mode="transient", t_end=0.02, history_interval=0.01,
                  outputs=("metrics", "history"))
    case = Case("spectral", scene, 16, {"start": "perturbed", "perturbation": 1e-2})
    first, a, _ = run_case(case, estimate=None)
    for ra in (2e4, 5e4):  # other eigenproblems in between
        run_case(Case("spectral", Scene(ra=ra, outputs=("metrics", "eigenvalues")), 16),
                 estimate=None)
    again, b, _ = run_case(case, estimate=None)
    assert again["run_extra"]["eigenvalue"] == first["run_extra"]["eigenvalue"]
    np.testing.assert_array_equal(a.history.nu_hot, b.history.nu_hot)


def test_the_implicit_solver_is_a_performance_knob_of_the_transient_march():
    """implicit_solver = lu against the default fast solve, through the conformance kit's own
    check on a transient scene (the kit's smoke scene is steady, where the knob does
    nothing): every metric to the declared invariance_tol, from rest to t = 0.1 at Ra = 1e5
    on degree 16 (2 000 steps)."""
    from cavitybench.api.metrics import compute_metrics
    from cavitybench.harness.conformance import check_performance_knobs
    from cavitybench.harness.runner import solve_case
    from cavitybench.plugins import registry

    scene = Scene(ra=1e5, mode="transient", t_end=0.1, history_interval=0.01)
    sol, _ = solve_case(Case("spectral", scene, 16, {}))
    assert sol.status == "converged"
    check_performance_knobs(registry.get_solver_class("spectral"), scene, 16,
                            compute_metrics(sol, scene.aspect))
