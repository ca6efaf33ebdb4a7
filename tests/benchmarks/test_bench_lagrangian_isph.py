"""Timings of the Lagrangian ISPH solver (pytest-benchmark; recorded, never asserted).

The step benchmark reports the cost per particle-step and its breakdown (neighbour search,
assembly, PPE, the rest) in ``extra_info``; the issue's goal is 10 us per particle-step at
80 x 80.
"""

import numpy as np
import pytest

from cavitybench.analysis import literature
from cavitybench.api.scene import Scene
from cavitybench.harness.runner import Case, solve_case

from . import assert_nu_accuracy

pytestmark = pytest.mark.benchmark


def _warm_model(n, ra=1e5, steps=100):
    from cavitybench_solvers.lagrangian_isph.scheme import LagrangianISPH

    m = LagrangianISPH(n, ra, 0.71)
    for _ in range(steps):  # compile the pair loops, leave the start-up transient
        m.step(m.time_step()[0])
    return m


@pytest.mark.parametrize("n", [40, 80])
def test_bench_time_step(benchmark, n):
    """One full step at Ra = 1e5 after 100 steps (particles already moving)."""
    from cavitybench_solvers.lagrangian_isph.scheme import Timings

    m = _warm_model(n)
    m.timings = Timings()
    dt = m.time_step()[0]
    benchmark.pedantic(m.step, args=(dt,), rounds=20, iterations=1, warmup_rounds=2)
    per = m.timings.per_particle_step_us(m.n)
    benchmark.extra_info.update({"particles": m.n, **{f"us_per_particle_step_{k}": v
                                                     for k, v in per.items()},
                                 "ppe_iterations_per_step":
                                 m.timings.ppe_iterations / m.timings.steps})
    assert np.all(np.isfinite(m.u))


@pytest.mark.slow
@pytest.mark.parametrize("ra,n", [(1e3, 40), (1e5, 80)])
def test_bench_to_steady(benchmark, ra, n):  # measured before batch means: -0.50 % at 1e5
    """From the seed's initial state to the windowed steady state."""
    def run():
        return solve_case(Case("lagrangian-isph", Scene(ra=ra), n))

    sol, peak = benchmark.pedantic(run, rounds=1, iterations=1)
    ref = literature.primary(ra, "nu_hot_mean")
    benchmark.extra_info.update({"steps": sol.run.steps, "peak_memory_mb": peak,
                                 "reference": f"{ref.source} {ref.value}"})
    assert_nu_accuracy(benchmark, sol, ra, 1.5e-2)


@pytest.mark.parametrize("n", [80, 113])
def test_bench_checkpoint_save_and_restore(benchmark, tmp_path, n):
    """A checkpoint of the particle state with its preconditioner (LU at 80^2, AMG at 113^2):
    save, then load and restore into a fresh model (the preconditioner rebuilt); the file's
    size in ``extra_info``. What a run pays every ``--checkpoint-every`` seconds, and once on
    a resume."""
    from cavitybench.api.checkpoint import Checkpoint
    from cavitybench_solvers.lagrangian_isph.scheme import LagrangianISPH

    m = _warm_model(n, ra=1e6, steps=20)
    ck = Checkpoint(tmp_path / "c.npz", identity={"n": n})

    def save_and_restore():
        arrays, meta = m.state()
        ck.save(arrays, {"model": meta})
        arrays, state = ck.load()
        fresh = LagrangianISPH(n, 1e6, 0.71)
        fresh.restore(arrays, state["model"])
        return fresh

    fresh = benchmark.pedantic(save_and_restore, rounds=5, iterations=1, warmup_rounds=1)
    benchmark.extra_info.update({"particles": m.n, "preconditioner": m.preconditioner_kind(),
                                 "file_mb": ck.path.stat().st_size / 1e6})
    assert np.array_equal(fresh.pos, m.pos) and fresh.t == m.t
