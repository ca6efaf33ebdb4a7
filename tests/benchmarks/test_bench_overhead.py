"""What a study adds to each run (issue 34): a sweep of tiny runs (fd at 9^2, a few ms of solve
each) through :func:`cavitybench.harness.execution.run_cases`, each run in its own child,
warm (forked by the server of :mod:`cavitybench.harness.warm`) and cold (a fresh interpreter,
``CAVITYBENCH_WARM=0``), in interleaved blocks so that both see the same machine.

The overhead of a run is the study's wall time per run less the run's own ``wall_s``: the
child's start and end, its row and arrays written, the claim, the hard-limit bookkeeping.
Recorded in ``extra_info`` (milliseconds per run, and the cold/warm ratio), never asserted.
``CAVITYBENCH_BENCH_RUNS`` sets the warm runs (1 000 by default when timed, 40 in the test
tier; a fifth as many run cold).
"""

import os
import time

import pytest

from cavitybench.api.scene import Scene
from cavitybench.harness import warm
from cavitybench.harness.execution import run_cases
from cavitybench.harness.runner import Case
from cavitybench.harness.store import ResultStore

from . import size

pytestmark = pytest.mark.benchmark

BLOCKS = 10


def _block(store, first: int, count: int, cold: bool) -> tuple[float, float]:
    """(study wall time, sum of the runs' own wall_s) of ``count`` new tiny runs."""
    cases = [Case("fd", Scene(ra=1e3 + first + k), 9, {}) for k in range(count)]
    before = os.environ.get(warm.WARM_ENV)
    os.environ[warm.WARM_ENV] = "0" if cold else "1"
    try:
        t0 = time.perf_counter()
        rows = run_cases(cases, store, estimate=False, quiet=True)
        wall = time.perf_counter() - t0
    finally:
        if before is None:
            del os.environ[warm.WARM_ENV]
        else:
            os.environ[warm.WARM_ENV] = before
    assert all(r["status"] == "converged" for r in rows.values())
    return wall, sum(r["wall_s"] for r in rows.values())


def test_bench_run_overhead(benchmark, tmp_path, request):
    runs = size(request.config, "CAVITYBENCH_BENCH_RUNS", 1000, 40)
    per_block = max(runs // BLOCKS, 1)
    cold_per_block = max(per_block // 5, 1)
    store = ResultStore(tmp_path / "store")
    _block(store, 10**6, 2, cold=False)  # the server started, its modules learnt
    totals = {"warm": [0.0, 0.0, 0], "cold": [0.0, 0.0, 0]}

    def sweep():
        first = 0
        for _ in range(BLOCKS):
            for kind, count in (("warm", per_block), ("cold", cold_per_block)):
                wall, own = _block(store, first, count, cold=kind == "cold")
                first += count
                totals[kind][0] += wall
                totals[kind][1] += own
                totals[kind][2] += count

    benchmark.pedantic(sweep, rounds=1, iterations=1)
    for kind, (wall, own, count) in totals.items():
        benchmark.extra_info[f"{kind}_runs"] = count
        benchmark.extra_info[f"{kind}_wall_ms_per_run"] = 1e3 * wall / count
        benchmark.extra_info[f"{kind}_overhead_ms_per_run"] = 1e3 * (wall - own) / count
    benchmark.extra_info["cold_over_warm_overhead"] = (
        benchmark.extra_info["cold_overhead_ms_per_run"]
        / benchmark.extra_info["warm_overhead_ms_per_run"])
    print({k: round(v, 2) if isinstance(v, float) else v
           for k, v in benchmark.extra_info.items()})
