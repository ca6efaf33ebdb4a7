"""Timings of the FEM solver (pytest-benchmark; speed recorded, never asserted; the accuracy
each timing bought is asserted)."""

import numpy as np
import pytest

from cavitybench.runner import Case, solve_case
from cavitybench.scene import Scene

from . import assert_nu_accuracy

pytestmark = pytest.mark.benchmark


@pytest.mark.parametrize("n", [16, 32])
def test_bench_jacobian_assembly(benchmark, n):
    """One Newton Jacobian assembly (the kernel that, with the LU, dominates)."""
    from cavitybench_solvers.fem.discretisation import TaylorHood

    m = TaylorHood(n, 1e5, 0.71)
    z = m.conduction_state()
    J = benchmark(m.jacobian, z)
    benchmark.extra_info.update({"dofs": int(z.size), "jacobian_nnz": int(J.nnz)})
    # the Jacobian it timed is the derivative of the residual (a directional difference)
    dz = 1e-7 * np.sin(np.arange(z.size))
    dz[m.dirichlet] = 0.0
    fd = (m.residual(z + dz) - m.residual(z - dz)) / 2
    free = np.setdiff1d(np.arange(z.size), m.dirichlet)
    assert np.allclose((J @ dz)[free], fd[free], rtol=1e-5, atol=1e-9 * np.abs(fd).max())


@pytest.mark.parametrize("n,grading,bound", [
    (16, 1.0, 2.5e-3),  # measured -0.174 %
    pytest.param(29, 0.8, 1e-4, marks=pytest.mark.slow),  # the 0.01 % target
    pytest.param(32, 1.0, 1e-4, marks=pytest.mark.slow)])  # measured -0.006 %
def test_bench_steady_ra1e6(benchmark, n, grading, bound):
    """Cold start to Ra = 1e6 by continuation. The issue's 6 s goal is for the coarsest mesh
    with Nu within 0.01 %: 29^2 at grading 0.8 (tests/validation/test_fem_targets.py); 32^2
    at the default grading is the coarsest that also meets the 0.1 % velocity target."""
    def run():
        return solve_case(Case("fem", Scene(ra=1e6), n, {"grading": grading}))

    sol, peak = benchmark.pedantic(run, rounds=1, iterations=1)
    benchmark.extra_info.update({"factorisations": sol.run.extra["factorisations"],
                                 "peak_memory_mb": peak})
    assert_nu_accuracy(benchmark, sol, 1e6, bound)
