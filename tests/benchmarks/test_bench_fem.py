"""Timings of the FEM solver (pytest-benchmark; recorded, never asserted)."""

import numpy as np
import pytest

from cavitybench import reference
from cavitybench.runner import Case, solve_case
from cavitybench.scene import Scene

pytestmark = pytest.mark.benchmark


@pytest.mark.parametrize("n", [16, 32])
def test_bench_jacobian_assembly(benchmark, n):
    """One Newton Jacobian assembly (the kernel that, with the LU, dominates)."""
    from cavitybench_solvers.fem.discretisation import TaylorHood

    m = TaylorHood(n, 1e5, 0.71)
    z = m.conduction_state()
    J = benchmark(m.jacobian, z)
    benchmark.extra_info.update({"dofs": int(z.size), "jacobian_nnz": int(J.nnz)})


@pytest.mark.parametrize("n,grading", [
    (16, 1.0), pytest.param(29, 0.8, marks=pytest.mark.slow),
    pytest.param(32, 1.0, marks=pytest.mark.slow)])
def test_bench_steady_ra1e6(benchmark, n, grading):
    """Cold start to Ra = 1e6 by continuation. The issue's 6 s goal is for the coarsest mesh
    with Nu within 0.01 %: 29^2 at grading 0.8 (tests/validation/test_fem_targets.py); 32^2
    at the default grading is the coarsest that also meets the 0.1 % velocity target."""
    def run():
        return solve_case(Case("fem", Scene(ra=1e6), n, {"grading": grading}))

    sol, peak = benchmark.pedantic(run, rounds=1, iterations=1)
    ref = reference.primary(1e6, "nu_hot_mean")
    benchmark.extra_info.update({"nu_hot_mean": sol.nu_hot_mean,
                                 "nu_rel_error": sol.nu_hot_mean / ref.value - 1,
                                 "factorisations": sol.run.extra["factorisations"],
                                 "peak_memory_mb": peak})
    assert np.isfinite(sol.nu_hot_mean)
