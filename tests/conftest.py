import os

# Determinism and fair timings: one BLAS/OpenMP thread in tests.
os.environ.setdefault("OMP_NUM_THREADS", "1")

# The entry-point cache of this session's processes (cavitybench.plugins.entrypoints) in a directory of
# its own, removed at the end: tests leave nothing in the user's ~/.cache.
if "CAVITYBENCH_CACHE_DIR" not in os.environ:
    import atexit
    import shutil
    import tempfile

    os.environ["CAVITYBENCH_CACHE_DIR"] = tempfile.mkdtemp(prefix="cavitybench-test-cache-")
    atexit.register(shutil.rmtree, os.environ["CAVITYBENCH_CACHE_DIR"], ignore_errors=True)


import pytest  # noqa: E402


@pytest.fixture
def require_solver():
    """``require_solver(name)``: skip a test of an external code's adapter when the code is
    missing, unless CI says it must be there (``CAVITYBENCH_REQUIRE_EXTERNAL=1``: a missing
    code then fails the test, so an adapter's tests never vanish silently)."""
    from cavitybench.plugins import registry

    def require(name: str) -> None:
        entry = registry.entry(name)
        if entry.available:
            return
        if os.environ.get("CAVITYBENCH_REQUIRE_EXTERNAL") == "1":
            pytest.fail(f"{name} must be available here (CAVITYBENCH_REQUIRE_EXTERNAL=1): "
                        f"{entry.reason}")
        pytest.skip(f"{name} unavailable: {entry.reason}")
    return require
