"""The timing dashboard from saved pytest-benchmark runs."""

import os
import subprocess
import sys

import pytest

from cavitybench.cli import main


def test_dashboard_from_two_benchmark_runs(tmp_path, monkeypatch):
    bench = tmp_path / "test_tiny_bench.py"
    bench.write_text("import numpy as np\n\ndef test_sum(benchmark):\n"
                     "    benchmark.extra_info['nu_err'] = 0.001\n"
                     "    benchmark(lambda: np.sum(np.arange(1000)))\n")
    storage = tmp_path / "bench-history"
    # a pytest of its own: not an xdist worker, whose variables would switch benchmarks off
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_XDIST")}
    for name in ("first", "second"):
        subprocess.run([sys.executable, "-m", "pytest", str(bench), "-q", "-p", "no:cacheprovider",
                        "--benchmark-enable", "--benchmark-only", "-o", "addopts=",
                        f"--benchmark-storage=file://{storage}", f"--benchmark-save={name}"],
                       check=True, capture_output=True, cwd=tmp_path, env=env)
    monkeypatch.chdir(tmp_path)
    main(["dashboard", "--history", str(storage), "--out", "dash"])
    md = (tmp_path / "dash" / "dashboard.md").read_text()
    assert "2 saved runs on 1 machine(s)" in md
    assert md.count("| test\\_sum |") == 2 and "nu_err 0.001".replace("_", "\\_") in md


def test_dashboard_names_say_solver_and_resolution():
    from cavitybench.report.dashboard import display_name

    bench = {"name": "test_bench_steady_ra1e6[30-cosine-0.01]",
             "fullname": "tests/benchmarks/test_bench_fem.py::test_bench_steady_ra1e6"
                         "[30-cosine-0.01]",
             "params": {"n": 30, "grading": "cosine", "bound": 0.01}}
    assert display_name(bench) == "fem: steady ra1e6 (resolution 30, grading cosine)"
    bench = {"name": "test_bench_time_step[40]", "params": {"n": 40},
             "fullname": "tests/benchmarks/test_bench_lagrangian_isph.py::test_bench_time_step[40]"}
    assert display_name(bench) == "lagrangian-isph: time step (resolution 40)"
    assert display_name({"name": "test_sum", "fullname": "t.py::test_sum"}) == "test_sum"


def test_dashboard_without_history_is_an_input_error(tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["dashboard", "--history", str(tmp_path / "none")])
    assert exc.value.code == 2
