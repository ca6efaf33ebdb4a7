"""Dask for real (issue 34): a scheduler and two workers started as programs (``dask scheduler``,
``dask worker``), listening on 127.0.0.1 only, a store all of them share, one worker killed with
SIGKILL in the middle of a sweep.

The runs are of a counting solver: an external program (the command protocol,
:mod:`cavitybench.plugins.command`) that writes the conduction state and appends one line to a
log each time it runs (key, the worker that ran it, start and end time), so that the test
counts what was computed, not only what was stored. Every loop is bounded in count and time,
and every process is ended in ``finally``.

The fast tier runs 40 runs; ``pytest -m slow`` the 500 of the issue.
"""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest

from cavitybench.api.scene import Scene
from cavitybench.harness.execution import MEMORY_RESOURCE, UNMODELLED_MB, run_cases
from cavitybench.harness.runner import Case
from cavitybench.harness.store import ResultStore

pytest.importorskip("distributed")

COUNTING_PROGRAM = '''
import json, os, sys, time
import numpy as np
t0 = time.time()
spec = json.load(open(sys.argv[1]))
n = spec["resolution"]
x = np.linspace(0.0, spec["scene"]["aspect"], n)
y = np.linspace(0.0, 1.0, n)
T = np.repeat((1.0 - x / x[-1])[:, None], n, axis=1)
time.sleep(float(os.environ.get("COUNTING_SLEEP", "0")))
np.savez(sys.argv[2], status=np.array("converged"), reason=np.array(""), x=x, y=y,
         u=np.zeros((n, n)), v=np.zeros((n, n)), T=T)
line = json.dumps({"ra": spec["scene"]["ra"], "worker": os.environ.get("CAVITYBENCH_PARENT_PID"),
                   "start": t0, "end": time.time()})
with open(os.environ["COUNTING_LOG"], "a") as fh:
    fh.write(line + "\\n")
'''

SOLVERS = """
[solvers.counting]
command = ["{python}", "{here}/counting.py", "{input}", "{output}"]
description = "conduction state, and one log line per run (tests/test_dask_cluster.py)"
resolution_meaning = "nodes per side"
default_resolution = 5
min_resolution = 3
refinement_ladder = [5, 9, 17]
"""


def _start(argv, env, log):
    return subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)


def _end(proc):
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    proc.wait(timeout=30)


def _wait_for(what, check, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"{what} not within {timeout} s")


def _campaign(tmp_path, monkeypatch, runs: int, kill_after: int):
    from cavitybench.plugins import registry
    from cavitybench.plugins.command import SOLVERS_FILE_ENV

    dask = str(Path(sys.executable).with_name("dask"))
    (tmp_path / "counting.py").write_text(COUNTING_PROGRAM)
    (tmp_path / "solvers.toml").write_text(SOLVERS)
    count_log = tmp_path / "computed.log"
    monkeypatch.setenv(SOLVERS_FILE_ENV, str(tmp_path / "solvers.toml"))
    registry.forget_loaded()
    env = {**os.environ, "COUNTING_LOG": str(count_log), "COUNTING_SLEEP": "0.05",
           "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "10"}
    sched_file = tmp_path / "scheduler.json"
    logs = (tmp_path / "dask.log").open("w")
    procs = []
    try:
        procs.append(_start([dask, "scheduler", "--host", "127.0.0.1", "--port", "0",
                             "--no-dashboard", "--scheduler-file", str(sched_file)], env, logs))
        address = _wait_for("the scheduler file", lambda: sched_file.exists() and
                            json.loads(sched_file.read_text() or "{}").get("address"), 60)
        assert address.startswith("tcp://127.0.0.1:")
        # two threads, memory for one run at a time: the scheduler must not put two there
        held = 1.5 * UNMODELLED_MB
        workers = [_start([dask, "worker", "--scheduler-file", str(sched_file), "--host",
                           "127.0.0.1", "--nthreads", "2", "--no-nanny", "--no-dashboard",
                           "--name", f"w{k}", "--resources", f"{MEMORY_RESOURCE}={held:g}"],
                          env, logs) for k in range(2)]
        procs += workers
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        store = ResultStore(tmp_path / "store")
        cases = [Case("counting", Scene(ra=1e3 + k), 5, {}) for k in range(runs)]
        killed = {}

        def kill_one():
            def rows():
                return len(list(store.runs.glob("*.json"))) >= kill_after
            try:
                _wait_for("rows before the kill", rows, 300)
            except AssertionError:
                return
            killed["at_rows"] = len(list(store.runs.glob("*.json")))
            os.killpg(workers[0].pid, signal.SIGKILL)
            killed["pid"] = workers[0].pid

        killer = threading.Thread(target=kill_one, daemon=True)
        killer.start()
        rows = run_cases(cases, store, executor="dask", scheduler=address,
                         hard_timeout=120, estimate=False, quiet=True)
        killer.join(timeout=60)
        lines = [json.loads(x) for x in count_log.read_text().splitlines()]
        return cases, rows, killed, lines, workers
    finally:
        for proc in reversed(procs):
            _end(proc)
        logs.close()


@pytest.mark.parametrize("runs", [pytest.param(40, id="40"),
                                  pytest.param(500, id="500", marks=pytest.mark.slow)])
def test_a_sweep_on_a_cluster_loses_nothing_when_a_worker_dies(tmp_path, monkeypatch, runs):
    from cavitybench.plugins import registry

    try:
        cases, rows, killed, lines, workers = _campaign(tmp_path, monkeypatch, runs,
                                                        kill_after=runs // 3)
    finally:
        monkeypatch.delenv("CAVITYBENCH_SOLVERS_FILE", raising=False)
        registry.forget_loaded()
    assert killed, "the sweep ended before a worker was killed"
    # lost: nothing; every case has its converged row
    assert sorted(rows) == sorted(c.key for c in cases)
    assert all(r["status"] == "converged" for r in rows.values())
    # computed: each case once, but for what the killed worker was running (its 2 threads)
    per_case = Counter(round(x["ra"], 6) for x in lines)
    twice = [ra for ra, n in per_case.items() if n > 1]
    assert len(per_case) == runs and len(twice) <= 2, (len(per_case), twice)
    # both workers computed, the killed one only before it died
    by_worker = Counter(x["worker"] for x in lines)
    assert len(by_worker) == 2 and str(killed["pid"]) in by_worker
    # memory: the resource held one run per worker at a time, despite its two threads
    for worker in by_worker:
        spans = sorted((x["start"], x["end"]) for x in lines if x["worker"] == worker)
        overlaps = sum(b[0] < a[1] for a, b in zip(spans, spans[1:]))
        assert overlaps == 0, (worker, overlaps)
    print(json.dumps({"runs": runs, "killed_at_rows": killed["at_rows"],
                      "computed": len(lines), "computed_twice": len(twice),
                      "per_worker": dict(by_worker)}))
