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


#: The test files that take longest, longest first (seconds on one core, 23 December 2026).
#: xdist hands a file to whichever worker is free, in collection order: these go first, so
#: that the two workers end together instead of one waiting on a long file at the end.
LONGEST_FIRST = ("test_checkpoint.py", "test_execution.py", "test_physics.py",
                 "test_estimate.py", "test_cli.py", "test_study_scenes.py",
                 "test_solver_lagrangian_isph.py", "test_spectral_stability.py",
                 "test_reference.py", "test_conformance.py", "test_study.py",
                 "test_solver_spectral.py", "test_refine.py", "test_solver_fd.py",
                 "test_cost.py", "test_command.py", "test_store_safety.py")


def pytest_collection_modifyitems(config, items):
    """The longest files first (:data:`LONGEST_FIRST`); within a file, the order written."""
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
