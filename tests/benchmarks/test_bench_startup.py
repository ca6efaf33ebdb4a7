"""The cost of starting (issue 14): a small run as a whole process, beside the floor every
run pays whatever cavitybench does, the imports of NumPy and SciPy's sparse LU (pytest-
benchmark; speed recorded, never asserted). The ratio of the two medians is what cavitybench
adds; the floor itself is SciPy's (its vendored array_api_compat imports every NumPy submodule,
numpy.f2py and numpy.testing among them) and the machine's. The small run defers the NumPy
submodules no command uses and skips the collector's passes over what is alive at exit
(:mod:`cavitybench.harness.startup`), and reads its entry points from the cache
(:mod:`cavitybench.plugins.entrypoints`, warm after the first round), so it can come in under that
floor; the same run with ``CAVITYBENCH_EAGER_IMPORTS=1`` shows what the deferral saves."""

import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.benchmark

SMALL_RUN = ["run", "dvd-1e3", "--solver", "fd", "--resolution", "21", "--json"]


def _process(argv, env=None):
    out = subprocess.run([sys.executable, *argv], capture_output=True, text=True, check=True,
                         env=env)
    return out.stdout


def test_bench_import_floor(benchmark):
    """``import numpy, scipy.sparse.linalg`` in a fresh interpreter."""
    benchmark.pedantic(_process, args=(["-c", "import numpy, scipy.sparse.linalg"],),
                       rounds=7, iterations=1)


@pytest.mark.parametrize("imports", ["deferred", "eager"])
def test_bench_small_run(benchmark, imports):
    """``cavitybench run dvd-1e3 --solver fd --resolution 21 --json``, the whole process, as
    it runs (``deferred``) and with every NumPy submodule imported as SciPy asks (``eager``)."""
    from cavitybench.harness.startup import EAGER_ENV

    env = {k: v for k, v in os.environ.items() if k != EAGER_ENV}
    if imports == "eager":
        env[EAGER_ENV] = "1"
    code = "import sys; from cavitybench.cli import main; main(sys.argv[1:])"
    out = benchmark.pedantic(_process, args=(["-c", code, *SMALL_RUN], env), rounds=7,
                             iterations=1)
    row = json.loads(out)
    # what the timing bought: Nu against the scene's primary reference (reference_data/),
    # within 0.5 % (fd at 21^2 is -0.09 % from it)
    assert row["status"] == "converged"
    assert abs(row["verdict"]["nu_hot_mean"]["error"]) < 5e-3
