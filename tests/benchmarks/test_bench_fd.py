"""Timings of the finite-difference solver (pytest-benchmark).

Run with ``pytest tests/benchmarks --benchmark-only -m "benchmark or not benchmark"``; CI runs
each once with ``--benchmark-disable`` as a smoke test. Speed is recorded, not asserted; the
accuracy reached goes into ``extra_info`` next to the time.
"""

import pytest

from cavitybench.analysis import literature
from cavitybench.api.scene import Scene
from cavitybench.harness.runner import Case, solve_case

from . import assert_nu_accuracy

pytestmark = pytest.mark.benchmark


def _steady(ra, n):
    sol, peak = solve_case(Case("fd", Scene(ra=ra), n))
    return sol, peak


def _record(benchmark, sol, peak, ra):
    ref = literature.primary(ra, "nu_hot_mean")
    benchmark.extra_info.update({
        "nu_hot_mean": sol.nu_hot_mean,
        "reference": f"{ref.source} {ref.value}",
        "nu_rel_error": sol.nu_hot_mean / ref.value - 1,
        "peak_memory_mb": peak,
        "newton_iterations": sol.run.steps,
        "setup_s": sol.run.setup_s, "warmup_s": sol.run.warmup_s, "solve_s": sol.run.solve_s,
    })


def test_bench_steady_ra1e5_128(benchmark):
    sol, peak = benchmark.pedantic(_steady, args=(1e5, 128), rounds=3, iterations=1)
    _record(benchmark, sol, peak, 1e5)
    assert_nu_accuracy(benchmark, sol, 1e5, 2e-3)  # measured +0.117 %
    assert peak is None or peak < 1024  # issue target: at most 1 GB of peak memory


@pytest.mark.slow
@pytest.mark.parametrize("n,bound", [(128, 1e-2), (256, 3e-3)])  # second order from 161's
def test_bench_steady_ra1e6(benchmark, n, bound):
    sol, peak = benchmark.pedantic(_steady, args=(1e6, n), rounds=1, iterations=1)
    _record(benchmark, sol, peak, 1e6)
    assert_nu_accuracy(benchmark, sol, 1e6, bound)


def test_bench_residual_and_jacobian_81(benchmark):
    """Kernel level: one residual + Jacobian assembly at 81 x 81."""
    from cavitybench_solvers.fd.discretisation import Grid, VorticityStreamfunctionFD

    op = VorticityStreamfunctionFD(Grid.square_spacing(81), 1e5, 0.71)
    X = op.conduction_state()

    def step():
        op.residual(X)
        return op.jacobian(X)

    J = benchmark(step)
    assert J.shape == (3 * 81 * 81,) * 2
