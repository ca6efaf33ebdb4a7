"""What the error estimate costs: the companion run's time beside the run's own (issue 30:
at most 30 % of the run's wall time), for each solver at its default resolution, Ra = 1e5.

Run with ``pytest tests/benchmarks/test_bench_estimate.py --benchmark-only``; CI runs each
once with ``--benchmark-disable`` as a smoke test. The ratio is recorded in ``extra_info``
(``estimate_fraction``), not asserted.
"""

import pytest

from cavitybench.api.scene import load_scene
from cavitybench.harness.runner import Case, run_case

pytestmark = pytest.mark.benchmark


def _run(solver, resolution):
    row, _, _ = run_case(Case(solver, load_scene("dvd-1e5"), resolution))
    return row


@pytest.mark.parametrize("solver, resolution", [("fd", 81), ("fem", 24), ("grid-isph", 41),
                                                ("spectral", None)])
def test_bench_run_with_its_error_estimate(benchmark, solver, resolution):
    row = benchmark.pedantic(_run, args=(solver, resolution), rounds=1, iterations=1)
    own = row["wall_s"]
    extra = row.get("estimate_s") or 0.0  # the spectral tail is inside the run's own time
    benchmark.extra_info.update({"wall_s": own, "estimate_s": extra,
                                 "estimate_fraction": extra / own,
                                 "uncertainty_kind": row["uncertainty_kind"].get("nu_hot_mean")})
    assert row["uncertainty"]["nu_hot_mean"] is not None
