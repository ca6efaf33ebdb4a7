"""Timings of the grid-ISPH solver (pytest-benchmark; speed recorded, never asserted; the
accuracy each timing bought is asserted)."""

import numpy as np
import pytest

from cavitybench.analysis import literature
from cavitybench.api.scene import Scene
from cavitybench.harness.runner import Case, solve_case

from . import assert_nu_accuracy

pytestmark = pytest.mark.benchmark


def _model(n, ra=1e5):
    from cavitybench_solvers.grid_isph.scheme import GridISPH

    m = GridISPH(n, ra, 0.71)
    dt, _ = m.time_step()
    u, v, T = m.initial_state()
    for _ in range(3):  # factorise the PPE and leave the start-up transient
        u, v, T, _, _ = m.step(u, v, T, dt)
    return m, dt, (u, v, T)


@pytest.mark.parametrize("n", [41, 81, pytest.param(161, marks=pytest.mark.slow)])
def test_bench_time_step(benchmark, n):
    """One step of (63)-(69): predictor, PPE (factorised once), correction, Heun for T."""
    m, dt, state = _model(n)
    out = benchmark(m.step, *state, dt)
    benchmark.extra_info.update({"particles": m.n, "ghosts": int(m.ghosts.size),
                                 "ppe_lu_nnz": int(m._ppe_lu.L.nnz + m._ppe_lu.U.nnz)})
    assert np.all(np.isfinite(out[0]))


@pytest.mark.slow
@pytest.mark.parametrize("ra,bound", [(1e3, 1e-3), (1e4, 4e-3), (1e5, 1e-2), (1e6, 3e-2)])
def test_bench_seed_march_to_steady_81(benchmark, ra, bound):  # measured +0.03/-0.22/-0.65/-2.42 %
    """The seed's algorithm to the common steady criterion (default tolerance) at 81 x 81."""
    def run():
        return solve_case(Case("grid-isph", Scene(ra=ra), 81, {"steady_method": "march"}))

    sol, peak = benchmark.pedantic(run, rounds=1, iterations=1)
    ref = literature.primary(ra, "nu_hot_mean")
    benchmark.extra_info.update({"steps": sol.run.steps, "peak_memory_mb": peak,
                                 "reference": f"{ref.source} {ref.value}"})
    assert_nu_accuracy(benchmark, sol, ra, bound)


#: The Nu error each steady Newton run must reach, by resolution (measured at 25^2: -0.26,
#: -1.55, -6.35, -19.2 %; at 81^2 the seed-table values above)
NEWTON_BOUNDS = {25: {1e3: 5e-3, 1e4: 2.5e-2, 1e5: 8e-2, 1e6: 0.25},
                 41: {1e3: 5e-3, 1e4: 2e-2, 1e5: 4e-2, 1e6: 0.12},
                 81: {1e3: 1e-3, 1e4: 4e-3, 1e5: 1e-2, 1e6: 3e-2}}


@pytest.mark.parametrize("ra", [1e3, 1e4, 1e5, 1e6])
@pytest.mark.parametrize("n", [25, pytest.param(41, marks=pytest.mark.slow),
                               pytest.param(81, marks=pytest.mark.slow)])
@pytest.mark.parametrize("linear", ["gmres-nearest", pytest.param("lu", marks=pytest.mark.slow)])
def test_bench_steady_newton(benchmark, n, ra, linear):
    """The steady mode: Newton on the marched scheme's fixed point, continuation from 1e3,
    GMRES on the compact-stencil preconditioner (or the Jacobian's own LU, reused near
    convergence). The issue's goal: the four Ra at 81^2 in at most 30 s."""
    if n == 81 and linear == "lu":
        pytest.skip("the Jacobian's own LU at 81^2: ~10 s a factorisation, minutes per Ra")

    def run():
        return solve_case(Case("grid-isph", Scene(ra=ra), n, {"steady_method": "newton",
                                                              "newton_linear_solver": linear}))

    sol, peak = benchmark.pedantic(run, rounds=1, iterations=1)
    extra = sol.run.extra
    benchmark.extra_info.update({"nu_hot_mean": sol.nu_hot_mean, "newton_iterations":
                                 sol.run.steps, "peak_memory_mb": peak,
                                 **{k: extra[k] for k in ("factorisations", "reused",
                                                          "gmres_iterations")}})
    assert_nu_accuracy(benchmark, sol, ra, NEWTON_BOUNDS[n][ra])
