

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
