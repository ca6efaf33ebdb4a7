import os


def size(config, env: str, full: int, smoke: int) -> int:
    """How many runs, rows or tasks a benchmark takes: ``env`` if set, else ``full`` where the
    timings are taken (``--benchmark-enable``) and ``smoke`` in the test tier, where the
    benchmark runs once with timing off (``--benchmark-disable``, the default): CI checks that
    it works without spending minutes on its size."""
    if os.environ.get(env):
        return int(os.environ[env])
    timed = config.getoption("benchmark_enable") or not config.getoption("benchmark_disable")
    return full if timed else smoke


def assert_nu_accuracy(benchmark, sol, ra: float, bound: float) -> None:
    """Record the hot-wall Nu error against the primary reference and assert the accuracy
    the benchmark stands for: a timing is only worth the accuracy it bought (bounds: the
    measured error with a margin, stated at each call)."""
    from cavitybench.analysis import literature

    ref = literature.primary(ra, "nu_hot_mean")
    error = sol.nu_hot_mean / ref.value - 1
    benchmark.extra_info.update({"nu_hot_mean": sol.nu_hot_mean, "nu_rel_error": error})
    assert sol.status.value == "converged", sol.run.reason
    assert abs(error) <= bound, f"Nu error {error:+.3%} beyond {bound:.3%}"
