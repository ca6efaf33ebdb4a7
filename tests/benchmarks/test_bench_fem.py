"""Timings of the FEM solver (pytest-benchmark; speed recorded, never asserted; the accuracy
each timing bought is asserted)."""

import numpy as np
import pytest

from cavitybench.api.scene import Scene
from cavitybench.harness.runner import Case, solve_case

from . import assert_nu_accuracy

pytestmark = pytest.mark.benchmark


@pytest.mark.parametrize("n", [16, 32, 64])
def test_bench_jacobian_assembly(benchmark, n):
    """One Newton Jacobian: the free block in its factorisation order (the kernel that, with
    the LU, dominates a Newton step)."""
    from cavitybench_solvers.fem.discretisation import TaylorHood

    m = TaylorHood(n, 1e5, 0.71)
    z = m.conduction_state()
    J = benchmark(m.jacobian_free, z)
    benchmark.extra_info.update({"dofs": int(z.size), "jacobian_nnz": int(J.nnz)})
    # the Jacobian it timed is the derivative of the residual (a directional difference)
    order = m.free_order
    dz = np.zeros(z.size)
    dz[order] = 1e-7 * np.sin(np.arange(order.size))
    fd = ((m.residual(z + dz) - m.residual(z - dz)) / 2)[order]
    assert np.allclose(J @ dz[order], fd, rtol=1e-5, atol=1e-9 * np.abs(fd).max())


@pytest.mark.parametrize("n", [30, 64])
@pytest.mark.parametrize("ordering", ["nested_dissection", "colamd"])
def test_bench_factorisation(benchmark, n, ordering):
    """One LU of the Ra = 1e6 Newton matrix: SuperLU on the FEM's nested-dissection order
    (symmetric mode, the solver's choice) against SuperLU's own COLAMD; fill recorded, the
    solve checked."""
    import scipy.sparse.linalg as spla

    from cavitybench.numerics.sparse_lu import SymmetricOrderLU
    from cavitybench_solvers.fem.discretisation import TaylorHood

    m = TaylorHood(n, 1e6, 0.71)
    z = m.conduction_state()
    A = m.jacobian_free(z)
    factorise = SymmetricOrderLU if ordering == "nested_dissection" else spla.splu
    lu = benchmark.pedantic(factorise, args=(A,), rounds=3, iterations=1)
    fill = lu.fill if ordering == "nested_dissection" else lu.L.nnz + lu.U.nnz
    benchmark.extra_info.update({"unknowns": int(A.shape[0]), "fill": int(fill)})
    b = A @ np.random.default_rng(0).standard_normal(A.shape[0])  # a consistent right side
    assert np.linalg.norm(A @ lu.solve(b) - b) <= 1e-10 * np.linalg.norm(b)


def test_bench_side_by_side_ra1e6_30(benchmark):
    """The issue's side-by-side case (steady Ra = 1e6 from a cold start on the 30^2 cosine
    mesh, as ``dolfinx_cavity.py 30 -1 1e4 1e5 1e6``): the solve timed; its Nu is the fully
    converged value on this mesh to 1e-9 (against a run to newton_tol 1e-13), the accuracy at
    which the two codes are compared. Newton iterations and factorisations recorded."""
    def run(tol=None):
        opts = {} if tol is None else {"newton_tol": tol}
        return solve_case(Case("fem", Scene(ra=1e6), 30, opts))

    sol, peak = benchmark.pedantic(run, rounds=1, iterations=1)
    tight, _ = run(1e-13)
    benchmark.extra_info.update({"newton_iterations": sol.run.steps,
                                 "factorisations": sol.run.extra["factorisations"],
                                 "peak_memory_mb": peak})
    assert sol.nu_hot_mean == pytest.approx(tight.nu_hot_mean, rel=1e-9)
    assert_nu_accuracy(benchmark, sol, 1e6, 5e-4)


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
