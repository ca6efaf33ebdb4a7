"""The timing dashboard from saved pytest-benchmark runs."""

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
    for name in ("first", "second"):
        subprocess.run([sys.executable, "-m", "pytest", str(bench), "-q", "-p", "no:cacheprovider",
                        "--benchmark-enable", "--benchmark-only", "-o", "addopts=",
                        f"--benchmark-storage=file://{storage}", f"--benchmark-save={name}"],
                       check=True, capture_output=True, cwd=tmp_path)
    monkeypatch.chdir(tmp_path)
    main(["dashboard", "--history", str(storage), "--out", "dash"])
    md = (tmp_path / "dash" / "dashboard.md").read_text()
    assert "2 saved runs on 1 machine(s)" in md
    assert md.count("| test_sum |") == 2 and "nu_err 0.001" in md


def test_dashboard_without_history_is_an_input_error(tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["dashboard", "--history", str(tmp_path / "none")])
    assert exc.value.code == 2
