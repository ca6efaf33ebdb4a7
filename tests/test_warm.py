"""Warm run children (issue 34, :mod:`cavitybench.harness.warm`): the same rows as cold
children, the same isolation, one server per solver and environment, none left behind."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from cavitybench.api.scene import Scene
from cavitybench.harness import warm
from cavitybench.harness.execution import run_cases
from cavitybench.harness.runner import Case
from cavitybench.harness.store import ResultStore

#: Row fields that are timings or when the row was written: the rest must be bitwise equal.
TIMINGS = {"setup_s", "warmup_s", "solve_s", "wall_s", "cpu_s", "process_cpu_s",
           "peak_memory_mb", "timestamp", "row_sha256"}
EXTRA_TIMINGS = {"cpu_s", "process_cpu_s", "post_s", "cost_us_per_particle_step"}

#: One tiny case of every built-in solver (two of each, so that the second child finds the
#: modules the first one imported in its server).
CASES = [("fd", 1e4, 9, {}), ("fem", 1e4, 6, {}), ("spectral", 1e4, 12, {}),
         ("grid-isph", 1e3, 10, {}), ("lagrangian-isph", 1e3, 10, {"steady_max_time": 0.02})]


def _cases():
    return [Case(s, Scene(ra=ra * f), n, o) for s, ra, n, o in CASES for f in (1.0, 1.01)]


def _rows(store_dir, monkeypatch, on: bool):
    monkeypatch.setenv(warm.WARM_ENV, "1" if on else "0")
    store = ResultStore(store_dir)
    rows = run_cases(_cases(), store, estimate=False, quiet=True)
    return store, rows


def test_warm_rows_are_bitwise_the_cold_ones(tmp_path, monkeypatch):
    """Every field but the timings, and the array files byte for byte."""
    warm_store, warm_rows = _rows(tmp_path / "warm", monkeypatch, True)
    cold_store, cold_rows = _rows(tmp_path / "cold", monkeypatch, False)
    assert warm_rows.keys() == cold_rows.keys()
    for key in warm_rows:
        a = json.loads((warm_store.root / "runs" / f"{key}.json").read_text())
        b = json.loads((cold_store.root / "runs" / f"{key}.json").read_text())
        assert a["status"] in ("converged", "not_steady"), a["reason"]
        differ = {k for k in a.keys() | b.keys() if a.get(k) != b.get(k)} - TIMINGS
        extra_a, extra_b = json.loads(a.pop("run_extra")), json.loads(b.pop("run_extra"))
        differ.discard("run_extra")
        differ |= {f"run_extra.{k}" for k in extra_a.keys() | extra_b.keys()
                   if json.dumps(extra_a.get(k)) != json.dumps(extra_b.get(k))} - {
            f"run_extra.{k}" for k in EXTRA_TIMINGS}
        assert not differ, (a["solver"], sorted(differ))
        arrays = [(s.root / "runs" / f"{key}.npz").read_bytes() for s in (warm_store, cold_store)]
        assert arrays[0] == arrays[1], a["solver"]


def test_warm_children_are_forked_by_one_server_per_solver(tmp_path, monkeypatch):
    """The runs went through the servers (not cold), one per solver, each child in a session
    of its own; a changed environment starts a new server."""
    monkeypatch.setenv(warm.WARM_ENV, "1")
    warm.shutdown()
    store = ResultStore(tmp_path / "s")
    seen = []
    real = warm.Server.start

    def spy(self, argv, env):
        child = real(self, argv, env)
        sid, deadline = None, time.monotonic() + 2.0
        while sid != child.pid and time.monotonic() < deadline:  # it calls setsid first
            try:
                sid = os.getsid(child.pid)
            except ProcessLookupError:
                break
        seen.append((self.solver, self.proc.pid, child.pid, sid))
        return child

    monkeypatch.setattr(warm.Server, "start", spy)
    cases = [Case(s, Scene(ra=ra * f), n, o) for s, ra, n, o in CASES[:2] for f in (1.0, 1.1)]
    rows = run_cases(cases, store, estimate=False, quiet=True)
    assert all(r["status"] == "converged" for r in rows.values())
    assert [s for s, *_ in seen] == ["fd", "fd", "fem", "fem"]
    assert len({p for _, p, *_ in seen}) == 2  # one server per solver
    assert all(sid == child for *_, child, sid in seen)  # each child leads its session
    first = warm.server("fd")
    assert warm.server("fd") is first
    monkeypatch.setenv("OMP_NUM_THREADS", "1" if os.environ.get("OMP_NUM_THREADS") != "1"
                       else "2")
    assert warm.server("fd") is not first and not first.alive()
    warm.shutdown()


def test_off_switch_runs_cold(tmp_path, monkeypatch):
    monkeypatch.setenv(warm.WARM_ENV, "0")
    warm.shutdown()
    assert warm.server("fd") is None
    rows = run_cases([Case("fd", Scene(ra=1e3), 9, {})], ResultStore(tmp_path / "s"),
                     estimate=False, quiet=True)
    assert [r["status"] for r in rows.values()] == ["converged"]
    assert not warm._servers


def test_a_warm_child_keeps_its_process_cpu(tmp_path, monkeypatch):
    """``process_cpu_s`` of a warm child adds its server's start-up and imports: at least the
    CPU of importing NumPy and SciPy's sparse LU in a fresh interpreter, as a cold child's."""
    monkeypatch.setenv(warm.WARM_ENV, "1")
    cases = [Case("fd", Scene(ra=1e3 * f), 9, {}) for f in (1.0, 1.1)]
    rows = run_cases(cases, ResultStore(tmp_path / "s"), estimate=False, quiet=True)
    code = "import os, numpy, scipy.sparse.linalg; t = os.times(); print(t.user + t.system)"
    floor = subprocess.run([sys.executable, "-c", code],
                           capture_output=True, text=True, check=True)
    floor = float(floor.stdout)
    for row in rows.values():
        assert row["process_cpu_s"] > 0.8 * floor, (row["process_cpu_s"], floor)
        assert row["process_cpu_s"] > row["cpu_s"]


KILLED_STUDY = """
import sys, time
from cavitybench.harness import warm
s = warm.server("fd")
open(f"{s._dir}/run-x.stderr", "w").close()  # as a run child's stderr file would be
print(s.proc.pid, s._dir, flush=True)
time.sleep(600)
"""


def _killed_study(group: bool) -> tuple[int, str]:
    """(the server's pid, its folder) of a study killed with SIGKILL, alone or with its
    process group (its server with it)."""
    env = {**os.environ, warm.WARM_ENV: "1"}
    proc = subprocess.Popen([sys.executable, "-c", KILLED_STUDY], stdout=subprocess.PIPE,
                            text=True, env=env, start_new_session=group)
    pid, folder = proc.stdout.readline().split()
    assert os.path.isdir(folder)
    (os.killpg if group else os.kill)(proc.pid, signal.SIGKILL)
    proc.wait()
    return int(pid), folder


def test_a_server_ends_with_its_study_even_one_killed_with_sigkill(tmp_path):
    """... and removes its folder, which the killed study cannot."""
    pid, folder = _killed_study(group=False)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and (_alive(pid) or os.path.exists(folder)):
        time.sleep(0.05)
    assert not _alive(pid)
    assert not os.path.exists(folder)


def test_the_folder_of_a_server_killed_with_its_study_goes_with_the_next_server(
        tmp_path, monkeypatch):
    pid, killed = _killed_study(group=True)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and _alive(pid):
        time.sleep(0.05)
    assert os.path.isdir(killed)  # nobody was left to remove it
    import tempfile

    old = tempfile.mkdtemp(prefix=warm.FOLDER_PREFIX)  # of an older server: no pid file
    open(os.path.join(old, "socket"), "w").close()
    os.utime(old, (time.time() - 1000, time.time() - 1000))
    young = tempfile.mkdtemp(prefix=warm.FOLDER_PREFIX)  # a server starting right now
    monkeypatch.setenv(warm.WARM_ENV, "1")
    live = warm.server("fd")
    try:
        assert not os.path.exists(killed) and not os.path.exists(old)
        assert os.path.isdir(young) and os.path.isdir(live._dir)
    finally:
        os.rmdir(young)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.fixture(autouse=True)
def _no_server_left():
    yield
    warm.shutdown()
