"""Timings of the spectral march (pytest-benchmark; speed recorded, never asserted): one SBDF3
step with the implicit system solved fast (:mod:`cavitybench_solvers.spectral.implicit`) or
by the dense LU, at Ra = 2.15e6 with conducting walls, from a state off the steady one. The
step each timed is checked against the other's."""

import math

import numpy as np
import pytest

from cavitybench_solvers.spectral.discretisation import StreamfunctionTemperature
from cavitybench_solvers.spectral.march import SpectralMarch

pytestmark = pytest.mark.benchmark

RA = 2.15e6


def _march(n, implicit):
    model = StreamfunctionTemperature(n, n, 0.71, 1.0, "conducting", reduced=False)
    dt = 0.5 / ((0.25 * math.sqrt(RA) + 1.0) * n)
    march = SpectralMarch(model, RA, dt, 3, implicit=implicit)
    z0 = 1e-3 * np.random.default_rng(0).standard_normal(2 * model.M)
    march.start(z0, history=[0.9 * z0, 0.8 * z0])
    march.step()  # its solver set up outside the timing
    return march


@pytest.mark.parametrize("n", [24, 40])
@pytest.mark.parametrize("implicit", ["fast", "lu"])
def test_bench_spectral_march_step(benchmark, n, implicit):
    march = _march(n, implicit)
    state = (list(march._z), list(march._e), march.t, march.steps)

    def step():
        march._z, march._e, march.t, march.steps = list(state[0]), list(state[1]), *state[2:]
        return march.step()

    z = benchmark(step)
    other = _march(n, "lu" if implicit == "fast" else "fast")
    other._z, other._e, other.t, other.steps = list(state[0]), list(state[1]), *state[2:]
    assert np.allclose(z, other.step(), rtol=0, atol=1e-12 * np.max(np.abs(z)))
    benchmark.extra_info.update({"unknowns": int(z.size), "implicit": implicit})
