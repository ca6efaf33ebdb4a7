"""What the Dask scheduler costs per task (issue 34, docs/scaling.md): no-op tasks, each asking
for the resource ``memory_mb`` as a study's runs do, on a ``dask scheduler`` and two
``dask worker`` programs (one thread each, 127.0.0.1), submitted all at once and in a window
of 64 refilled as each finishes (what ``--executor dask`` does), in interleaved rounds.

Recorded in ``extra_info``, never asserted: milliseconds per task end to end, the seconds
before the last submission returns, and the scheduler's peak memory above its start, per
task. ``CAVITYBENCH_BENCH_TASKS`` sets the tasks (20 000 by default when timed, 200 in the
test tier).
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from . import size

pytestmark = pytest.mark.benchmark
pytest.importorskip("distributed")

ROUNDS = 2
WINDOW = 64


#: The task: a builtin, so that the workers unpickle it without this test module.
noop = abs


def _memory_mb(pid: int) -> dict:
    out = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(("VmHWM", "VmRSS")):
            out[line.split(":")[0]] = int(line.split()[1]) / 1024
    return out


def _cluster(tmp: Path):
    dask = str(Path(sys.executable).with_name("dask"))
    sched_file = tmp / "scheduler.json"
    log = (tmp / "dask.log").open("w")
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(sched_file)],
                              stdout=log, stderr=log, start_new_session=True)]
    deadline = time.monotonic() + 60
    while not (sched_file.exists() and sched_file.read_text()):
        if time.monotonic() > deadline:
            raise AssertionError("no scheduler file within 60 s")
        time.sleep(0.1)
    for _ in range(2):
        procs.append(subprocess.Popen([dask, "worker", "--scheduler-file", str(sched_file),
                                       "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny",
                                       "--no-dashboard", "--resources", "memory_mb=1500"],
                                      stdout=log, stderr=log, start_new_session=True))
    return procs, sched_file


def _end(procs):
    for proc in procs:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait(timeout=30)


def _round(tmp: Path, n: int, window: bool) -> dict:
    from distributed import Client, as_completed

    procs, sched_file = _cluster(tmp)
    try:
        with Client(scheduler_file=str(sched_file), timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
            base = _memory_mb(procs[0].pid)["VmRSS"]
            ask = {"pure": False, "resources": {"memory_mb": 1000}}
            t0 = time.perf_counter()
            if window:
                todo = iter(range(n))
                running = as_completed([client.submit(noop, k, **ask)
                                        for k in (next(todo) for _ in range(WINDOW))])
                submitted = time.perf_counter() - t0
                for fut in running:
                    fut.result()
                    k = next(todo, None)
                    if k is not None:
                        running.add(client.submit(noop, k, **ask))
            else:
                futures = [client.submit(noop, k, **ask) for k in range(n)]
                submitted = time.perf_counter() - t0
                for fut in as_completed(futures):
                    fut.result()
            wall = time.perf_counter() - t0
            peak = _memory_mb(procs[0].pid)["VmHWM"]
    finally:
        _end(procs)
    return {"ms_per_task": 1e3 * wall / n, "submit_s": submitted,
            "scheduler_growth_mb": peak - base, "kb_per_task": 1024 * (peak - base) / n}


def test_bench_dask_scheduler_per_task(benchmark, tmp_path, request):
    n = size(request.config, "CAVITYBENCH_BENCH_TASKS", 20_000, 200)
    results = {"all": [], "window": []}

    def rounds():
        for k in range(ROUNDS):
            for mode in ("all", "window"):
                folder = tmp_path / f"{mode}{k}"
                folder.mkdir()
                results[mode].append(_round(folder, n, mode == "window"))

    benchmark.pedantic(rounds, rounds=1, iterations=1)
    benchmark.extra_info.update({"tasks": n, **results})
    print(json.dumps(benchmark.extra_info, indent=1))
