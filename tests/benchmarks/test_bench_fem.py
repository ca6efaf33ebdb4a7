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


@pytest.mark.parametrize("n", [16, pytest.param(32, marks=pytest.mark.slow)])
def test_bench_steady_ra1e6(benchmark, n):
    """Cold start to Ra = 1e6 by continuation (the issue's 6 s goal is for 32^2)."""
    def run():
        return solve_case(Case("fem", Scene(ra=1e6), n))

    sol, peak = benchmark.pedantic(run, rounds=1, iterations=1)
    ref = reference.primary(1e6, "nu_hot_mean")
    benchmark.extra_info.update({"nu_hot_mean": sol.nu_hot_mean,
                                 "nu_rel_error": sol.nu_hot_mean / ref.value - 1,
                                 "peak_memory_mb": peak})
    assert np.isfinite(sol.nu_hot_mean)
