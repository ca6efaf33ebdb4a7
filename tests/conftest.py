import os

# Determinism and fair timings: one BLAS/OpenMP thread in tests.
os.environ.setdefault("OMP_NUM_THREADS", "1")


import pytest  # noqa: E402


@pytest.fixture
def require_solver():
    """``require_solver(name)``: skip a test of an external code's adapter when the code is
    missing, unless CI says it must be there (``CAVITYBENCH_REQUIRE_EXTERNAL=1``: a missing
    code then fails the test, so an adapter's tests never vanish silently)."""
    from cavitybench import registry

    def require(name: str) -> None:
        entry = registry.entry(name)
        if entry.available:
            return
        if os.environ.get("CAVITYBENCH_REQUIRE_EXTERNAL") == "1":
            pytest.fail(f"{name} must be available here (CAVITYBENCH_REQUIRE_EXTERNAL=1): "
                        f"{entry.reason}")
        pytest.skip(f"{name} unavailable: {entry.reason}")
    return require
