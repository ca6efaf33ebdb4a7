"""What the error estimate costs: the companion runs' time beside the run's own (issue 30:
at most 30 % of the run's wall time), for each solver at its default resolution.

Run with ``pytest tests/benchmarks/test_bench_estimate.py -n 0 --benchmark-enable
--benchmark-only -m "benchmark or not benchmark"``; CI runs the quick ones once with
``--benchmark-disable`` as a smoke test (Ra = 1e3 to 1e5, Lagrangian ISPH at 1e5 only), and
the rest are ``slow`` (each Lagrangian ISPH run with its companion at Ra = 1e6 takes 1.5-3
minutes; the file took 9.5 minutes alone before it held Ra = 1e3 and 1e4). The
ratio is recorded in ``extra_info`` (``estimate_fraction``), not asserted. ``estimate_s`` holds
every companion run the estimate made: the companion, a failed one before its fallback, and the
order check.

Each run is timed warm: the solver runs once first on a small case outside the store, so
that the run's wall time does not hold the process's one-time costs (imports, compiled
kernels loaded from their cache), which its companions, run after it, do not pay. Cold,
grid-isph's share at Ra = 1e5 read 17-19 % where warm it is 21 %.

A march's share also depends on how long each run takes to become steady, which for
Lagrangian ISPH differs between realisations: its Ra = 1e6 case runs three repeats, each with
its own companion, started from that repeat's fields (``Solver.companion_start``; its 20^2
companion diverges within a few hundred steps, and the 30^2 fallback is steady at t = 0.1).
``work_fraction``, the companion's unknowns x steps over the run's, is that share free of the
machine's speed for a march whose step costs the same per unknown (Lagrangian ISPH); for a
Newton solver it is not a cost.
"""

import pytest

from cavitybench.api.scene import load_scene
from cavitybench.harness.runner import Case, run_case
from cavitybench.harness.store import ResultStore
from cavitybench.plugins import registry

pytestmark = pytest.mark.benchmark


def _run(store, solver, scene, resolution, repeat):
    row, _, _ = run_case(Case(solver, load_scene(scene), resolution, repeat=repeat), store)
    return row


def _warm_up(solver):
    """One small run outside the store, so that the timed ones start warm."""
    cls = registry.get_solver_class(solver)
    run_case(Case(solver, load_scene("dvd-1e3"), cls.smoke_resolution or cls.min_resolution),
             None, estimate=None)


#: The solvers whose runs at Ra = 1e3 and 1e4 take a second or less (Lagrangian ISPH's take
#: half a minute each, and are slow)
QUICK = ("fd", "fem", "grid-isph", "spectral")


@pytest.mark.parametrize("solver, scene, resolution, repeat", [
    *[(s, f"dvd-{ra}", None, 0) for ra in ("1e3", "1e4") for s in QUICK],
    *[pytest.param("lagrangian-isph", f"dvd-{ra}", 40, 0, marks=pytest.mark.slow)
      for ra in ("1e3", "1e4")],
    ("fd", "dvd-1e5", 81, 0), ("fem", "dvd-1e5", 24, 0), ("grid-isph", "dvd-1e5", 41, 0),
    ("lagrangian-isph", "dvd-1e5", 40, 0), ("spectral", "dvd-1e5", None, 0),
    # at 1e6 Lagrangian ISPH's companions start from the run's fields: 20^2 diverges, and
    # its fallback at 30^2 is the companion
    *[pytest.param(s, "dvd-1e6", None, 0, marks=pytest.mark.slow)
      for s in ("fd", "fem", "grid-isph", "spectral")],
    *[pytest.param("lagrangian-isph", "dvd-1e6", 40, k, marks=pytest.mark.slow)
      for k in range(3)],
])
def test_bench_run_with_its_error_estimate(benchmark, tmp_path, solver, scene, resolution,
                                           repeat):
    store = ResultStore(tmp_path)
    _warm_up(solver)
    row = benchmark.pedantic(_run, args=(store, solver, scene, resolution, repeat), rounds=1,
                             iterations=1)
    own = row["wall_s"]
    extra = row.get("estimate_s") or 0.0  # the spectral tail is inside the run's own time
    disc = row.get("discretisation") or {}
    companion = store.get(disc["companion_key"]) if "companion_key" in disc else None
    benchmark.extra_info.update({"wall_s": own, "estimate_s": extra,
                                 "estimate_fraction": extra / own,
                                 "work_fraction": companion and (
                                     companion["unknowns"] * companion["steps"]
                                     / (row["unknowns"] * row["steps"])),
                                 "companions": disc.get("companions_tried"),
                                 "order_check": disc.get("order_check_resolution"),
                                 "uncertainty_kind": row["uncertainty_kind"].get("nu_hot_mean")})
    assert row["uncertainty"]["nu_hot_mean"] is not None
