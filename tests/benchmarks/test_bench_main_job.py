"""The main job (issue 32): ``cavitybench compare`` on its defaults in a fresh store, as the
README's first command runs it, timed as a whole process: wall time, CPU time of the command
and every process it started (``getrusage(RUSAGE_CHILDREN)``), peak resident memory of the
largest. Recorded in ``extra_info``, never asserted; the README's figure beside the command
comes from here or from ``/usr/bin/time -v`` on a fresh clone.

Timed (``--benchmark-enable``) it is the whole default comparison, about two minutes on two
cores; in the test tier it is one fd run (``compare --solvers fd --ra 1e3``), so that CI
checks the command and the measurement without their minutes.
"""

import json
import os
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.benchmark


def _timed(args: list[str], cwd) -> dict:
    """Wall and CPU seconds and peak MB of one command in a process of its own."""
    code = ("import resource, subprocess, sys, time, json\n"
            "t0 = time.perf_counter()\n"
            "subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL)\n"
            "wall = time.perf_counter() - t0\n"
            "r = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
            "print(json.dumps({'wall_s': wall, 'cpu_s': r.ru_utime + r.ru_stime,\n"
            "                  'peak_mb': r.ru_maxrss / 1024}))\n")
    out = subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_bench_main_job(benchmark, tmp_path, request):
    timed = request.config.getoption("benchmark_enable") or not request.config.getoption(
        "benchmark_disable")
    args = [sys.executable, "-m", "cavitybench.cli", "compare"]
    if not timed:
        args += ["--solvers", "fd", "--ra", "1e3"]
    result = {}

    def once():
        result.update(_timed(args, tmp_path))

    benchmark.pedantic(once, rounds=1, iterations=1)
    report = tmp_path / "results" / "reports" / "compare.md"
    assert report.is_file()
    benchmark.extra_info.update(result, full=timed, cores=len(os.sched_getaffinity(0)),
                                date=time.strftime("%Y-%m-%d"))
    print(benchmark.extra_info)
