"""Checkpoints: a run killed, or stopped by its time budget, resumes and gives the row an
uninterrupted run gives (cavitybench.api.checkpoint, and Lagrangian ISPH, the solver that uses it).
"""

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from cavitybench.api.checkpoint import Checkpoint, rng_state, set_rng_state
from cavitybench.api.scene import load_scene
from cavitybench.api.solver import Progress
from cavitybench.harness.runner import Case, run_case
from cavitybench.harness.store import ResultStore
from cavitybench.numerics.steady import BatchMeansMonitor

IDENTITY = {"key": "k", "solver": "s", "solver_version": "1"}


# ------------------------------------------------------------------ the file
def test_state_survives_the_file_bit_for_bit(tmp_path):
    ck = Checkpoint(tmp_path / "checkpoints" / "k.npz", identity=IDENTITY)
    x = np.random.default_rng(1).standard_normal(50)
    state = {"t": 0.1 + 0.2, "nan": math.nan, "inf": -math.inf, "tiny": 5e-324,
             "nested": {"list": [1, 2.5, None], "flag": True}}
    ck.save({"x": x, "i": np.arange(4, dtype=np.int32)}, state)
    arrays, back = Checkpoint(ck.path, identity=IDENTITY).load()
    assert np.array_equal(arrays["x"], x) and arrays["i"].dtype == np.int32
    assert back["t"] == 0.1 + 0.2 and back["tiny"] == 5e-324 and back["inf"] == -math.inf
    assert math.isnan(back["nan"]) and back["nested"] == state["nested"]
    assert ck.saves == 1


def test_off_without_a_path():
    ck = Checkpoint(None, interval_s=0.0)
    assert not ck.enabled and not ck.due() and ck.load() is None
    ck.save({"x": np.ones(2)}, {})  # a no-op
    ck.discard()


def test_due_after_the_interval(tmp_path):
    assert Checkpoint(tmp_path / "a.npz", interval_s=0.0).due()
    assert not Checkpoint(tmp_path / "a.npz", interval_s=1e9).due()
    assert not Checkpoint(tmp_path / "a.npz", interval_s=None).due()  # only at a timeout


@pytest.mark.parametrize("damage", ["garbage", "truncated", "another_run"])
def test_an_unusable_checkpoint_is_set_aside(tmp_path, capsys, damage):
    path = tmp_path / "checkpoints" / "k.npz"
    Checkpoint(path, identity=IDENTITY).save({"x": np.arange(1000.0)}, {"t": 1.0})
    if damage == "garbage":
        path.write_bytes(b"not a zip file")
    elif damage == "truncated":
        path.write_bytes(path.read_bytes()[:300])
    identity = {**IDENTITY, "key": "other"} if damage == "another_run" else IDENTITY
    assert Checkpoint(path, identity=identity).load() is None
    assert not path.exists()
    assert any(p.name.startswith("checkpoint-k.npz") for p in (tmp_path / "quarantine").iterdir())
    assert "set aside" in capsys.readouterr().err


def test_generator_states_round_trip():
    import random

    np.random.seed(3)
    random.seed(3)
    np.random.rand(7)
    state = json.loads(json.dumps(rng_state()))
    expected = (np.random.rand(5), random.random())
    np.random.seed(99)
    random.seed(99)
    set_rng_state(state)
    got = (np.random.rand(5), random.random())
    assert np.array_equal(got[0], expected[0]) and got[1] == expected[1]


def test_batch_means_monitor_resumes_exactly():
    t = np.linspace(0.001, 0.5, 500)
    signal_ = 1.0 + 0.01 * np.sin(40 * t) + np.exp(-20 * t)
    whole = BatchMeansMonitor(0.025, 4)
    first = BatchMeansMonitor(0.025, 4)
    for k, (tk, vk) in enumerate(zip(t, signal_)):
        whole.add(tk, 0.001, vk)
        if k < 237:
            first.add(tk, 0.001, vk)
    second = BatchMeansMonitor(0.025, 4)
    second.restore(json.loads(json.dumps(first.state())))
    for tk, vk in zip(t[237:], signal_[237:]):
        second.add(tk, 0.001, vk)
    assert second.means == whole.means
    assert second.drift == whole.drift and second.stderr == whole.stderr


# ------------------------------------------------------------------ Lagrangian ISPH
#: the solver's determinism case: to steady through preconditioner rebuilds (about 1 500
#: steps, some 10 s)
SCENE, RESOLUTION = "dvd-1e5", 20


#: The AMG path's case: a transient to t = 0.08 (about 500 steps, 26 hierarchies built), a
#: third of the steady march; the AMG state is what its test resumes, not the steady stop.
AMG_T_END = 0.08


def _case(preconditioner):
    scene = load_scene(SCENE)
    if preconditioner == "amg":
        scene = scene.with_(mode="transient", t_end=AMG_T_END)
    return Case("lagrangian-isph", scene, RESOLUTION, {"ppe_preconditioner": preconditioner})


def _answer(row, arrays):
    """What a run computed (metrics, their uncertainties, steps, reason, arrays), not what it
    measured of itself (times, memory, the checkpoint bookkeeping)."""
    from cavitybench.api.metrics import metric_names

    keys = [*metric_names(), "status", "reason", "steps", "t_final", "uncertainty"]
    return {k: row.get(k) for k in keys}, arrays


def _same(a, b):
    assert a[0] == b[0]
    assert sorted(a[1]) == sorted(b[1])
    for name in a[1]:
        assert np.array_equal(a[1][name], b[1][name], equal_nan=True), name


class _Uninterrupted(dict):
    """The reference run of each preconditioner path, never interrupted, made when first
    asked for."""

    def __init__(self, factory):
        super().__init__()
        self.factory = factory
        self.solve_s = {}  # each reference run's own march time, for budgets that cut it

    def __missing__(self, kind):
        store = ResultStore(self.factory.mktemp(f"whole-{kind}"))
        row, _, _ = run_case(_case(kind), store, checkpoint_every=1e9)
        assert row["status"] == "converged"
        assert row["run_extra"]["checkpoints_saved"] == 0
        self.solve_s[kind] = row["solve_s"]
        self[kind] = _answer(row, store.arrays(row["key"]))
        return self[kind]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    return _Uninterrupted(tmp_path_factory)


def test_a_timed_out_run_resumes_under_a_longer_budget(tmp_path, uninterrupted):
    """The AMG path (every run above 6400 particles): the hierarchy is rebuilt from its
    matrix with the generator state pyamg drew from."""
    store = ResultStore(tmp_path / "s")
    case = _case("amg")
    whole = uninterrupted["amg"]
    # a budget of half the whole march (a fixed 2 s: longer than the march on a fast day)
    budget = 0.5 * uninterrupted.solve_s["amg"]
    first, _, _ = run_case(case, store, progress=Progress(time_budget=budget),
                           checkpoint_every=None)
    assert first["status"] == "timeout"
    ckpt = tmp_path / "s" / "checkpoints" / f"{case.key}.npz"
    assert ckpt.exists(), "a timeout keeps its checkpoint for the retry"
    row, _, _ = run_case(case, store, force=True, checkpoint_every=None)
    assert row["run_extra"]["resumed_from"]["step"] > 0
    _same(_answer(row, store.arrays(case.key)), whole)
    assert not ckpt.exists(), "a finished run removes its checkpoint"


def test_a_killed_run_resumes_where_it_was_saved(tmp_path, uninterrupted):
    """SIGKILL in the middle of the march (the LU path), then the same command again."""
    case = _case("lu")
    store_dir = tmp_path / "s"
    argv = [sys.executable, "-m", "cavitybench.cli", "run", SCENE, "--solver",
            "lagrangian-isph", "--resolution", str(RESOLUTION), "--option",
            "ppe_preconditioner=lu", "--store", str(store_dir), "--checkpoint-every", "0.2",
            "--json"]
    ckpt = store_dir / "checkpoints" / f"{case.key}.npz"
    reader = Checkpoint(ckpt, identity={"key": case.key, "solver": case.solver_name,
                                        "solver_version": case.cls.version})
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    # the kill lands inside the span the result averages (the last four windows of 0.025
    # before the steady stop at t = 0.25), so the open window's sums and the kept windows
    # must come back too
    while True:
        assert time.time() < deadline and proc.poll() is None, "not killed in time"
        saved = reader.load() if ckpt.exists() else None
        if saved is not None and saved[1]["model"]["t"] > 0.16:
            break
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    store = ResultStore(store_dir)
    assert not store.has(case.key), "the run finished before the kill: nothing was tested"
    out = subprocess.run(argv, capture_output=True, text=True)
    # converged, and under-resolved at 20^2 by its error bar (exit code 4)
    assert out.returncode == 4, out.stderr
    assert json.loads(out.stdout)["status"] == "converged"
    row = store.get(case.key)
    assert row["run_extra"]["resumed_from"]["step"] > 0
    _same(_answer(row, store.arrays(case.key)), uninterrupted["lu"])
    assert not ckpt.exists()


def test_a_study_retries_a_timed_out_run_from_its_checkpoint(tmp_path, uninterrupted):
    """The study path (each run in a child process, cavitybench.harness.execution): a run stopped by
    its budget saves on the way out; the study repeated without the budget retries it (a
    lifted harness limit) and the retry resumes, to the uninterrupted run's answer. The
    interval reaches the child (periodic saves before the stop)."""
    from cavitybench.harness.execution import run_cases

    case = _case("lu")
    store = ResultStore(tmp_path / "s")
    whole = uninterrupted["lu"]
    budget = 0.5 * uninterrupted.solve_s["lu"]  # half the march, whatever the machine's speed
    first = run_cases([case], store, time_budget=budget, checkpoint_every=0.05)[case.key]
    assert first["status"] == "timeout"
    assert first["run_extra"]["checkpoints_saved"] > 1
    row = run_cases([case], store, checkpoint_every=1e9)[case.key]
    assert row["run_extra"]["resumed_from"]["step"] > 0
    assert row["run_extra"]["checkpoints_saved"] == 0
    _same(_answer(row, store.arrays(case.key)), whole)


def test_sigterm_saves_the_step_it_interrupts(tmp_path, uninterrupted):
    """The hard time limit's SIGTERM to a run's child: the march saves at the end of its step
    and exits with 143 (a newer state than its last periodic save), and the retry resumes
    from that step, to the uninterrupted answer. A second SIGTERM, or one outside a polling
    march, still exits at once (cavitybench.api.checkpoint.terminate_gracefully)."""
    from cavitybench.harness.execution import CaseSpec

    case = _case("lu")
    store_dir = tmp_path / "s"
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(vars(CaseSpec.of(case, checkpoint_every=1.0))))
    ckpt = store_dir / "checkpoints" / f"{case.key}.npz"
    reader = Checkpoint(ckpt, identity={"key": case.key, "solver": case.solver_name,
                                        "solver_version": case.cls.version})
    proc = subprocess.Popen([sys.executable, "-P", "-m", "cavitybench.harness.execution", str(spec),
                             str(store_dir)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not ckpt.exists():
        assert time.time() < deadline and proc.poll() is None, "no periodic save"
        time.sleep(0.02)
    periodic = reader.load()[1]["step"]
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 143
    store = ResultStore(store_dir)
    assert not store.has(case.key)
    stopped = reader.load()[1]["step"]
    assert stopped > periodic
    row, _, _ = run_case(case, store, force=True, checkpoint_every=1e9)
    assert row["run_extra"]["resumed_from"]["step"] == stopped
    _same(_answer(row, store.arrays(case.key)), uninterrupted["lu"])


def test_sigterm_outside_a_polling_march_exits_at_once():
    code = ("import signal, time\n"
            "from cavitybench.api.checkpoint import terminate_gracefully\n"
            "signal.signal(signal.SIGTERM, terminate_gracefully)\n"
            "print('ready', flush=True)\n"
            "time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    t0 = time.time()
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=10) == 143 and time.time() - t0 < 5



class _Killed(BaseException):
    """What a SIGKILL is to the solver: it ends the run there (not an error row)."""


class _KilledAt(Checkpoint):
    """A checkpoint that saves at the ``at``-th poll (a march polls once a step, at its end)
    and then ends the run, as a kill right after that save would."""

    def __init__(self, path, at, identity):
        super().__init__(path, None, identity)
        self.at, self.polls = at, 0

    def due(self):
        self.polls += 1
        return self.polls == self.at

    def save(self, arrays, state):
        super().save(arrays, state)
        if self.polls == self.at:
            raise _Killed


def test_the_grid_isph_march_resumes_at_any_step(tmp_path):
    """Grid ISPH marching to steady (the seed's way, ``steady_method=march``), killed 100
    steps before its steady stop, inside the steady monitor's window (0.02 in time, some 245
    steps here): resumed, the same row as the march never stopped, so the monitor's
    snapshots and the history came back with the fields."""
    from cavitybench.api.arrays import solution_arrays
    from cavitybench.harness.runner import make_row, solve_case

    case = Case("grid-isph", load_scene("dvd-1e5"), 41, {"steady_method": "march"})

    def answer(solution):
        return _answer(make_row(case, solution), solution_arrays(case.scene, solution))

    whole, _ = solve_case(case, Progress())
    assert whole.run.status == "converged"
    path = tmp_path / "checkpoints" / f"{case.key}.npz"
    identity = {"key": case.key}
    with pytest.raises(_Killed):
        solve_case(case, Progress(checkpoint=_KilledAt(path, whole.run.steps - 100, identity)))
    resumed, _ = solve_case(case, Progress(checkpoint=Checkpoint(path, None, identity)))
    assert resumed.run.extra["resumed_from"]["step"] == whole.run.steps - 100
    _same(answer(resumed), answer(whole))
    # and stopped by its budget, it saves on the way out and the retry goes on from there
    path = tmp_path / "budget.npz"
    stopped, _ = solve_case(case, Progress(time_budget=0.5 * whole.run.solve_s,
                                           checkpoint=Checkpoint(path, None, identity)))
    assert stopped.run.status == "timeout" and path.exists()
    resumed, _ = solve_case(case, Progress(checkpoint=Checkpoint(path, None, identity)))
    assert resumed.run.extra["resumed_from"]["step"] == stopped.run.steps
    _same(answer(resumed), answer(whole))


STOP_ON_CTRL_C = ("import signal, sys\n"
                  "signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal\n"
                  "from cavitybench.cli import main\n"
                  "main(sys.argv[1:])\n")


@pytest.mark.parametrize("command", ["compare", "run"])
def test_ctrl_c_stops_at_once_and_keeps_the_state(tmp_path, command):
    """Ctrl-C on a study stops its running child (SIGTERM: the march saves the step it is in)
    instead of waiting for the run to end, and records nothing of it, so the study run again
    resumes it; ``cavitybench run --store`` does the same in its own process. Exit code 130,
    'aborted'."""
    case = Case("lagrangian-isph", load_scene(SCENE), RESOLUTION, {})
    store_dir = tmp_path / "s"
    args = (["compare", "--solvers", "lagrangian-isph", "--ra", "1e5", "--resolution",
             f"lagrangian-isph={RESOLUTION}", "--out", str(tmp_path / "out")]
            if command == "compare" else
            ["run", SCENE, "--solver", "lagrangian-isph", "--resolution", str(RESOLUTION)])
    proc = subprocess.Popen([sys.executable, "-c", STOP_ON_CTRL_C, *args, "--store",
                             str(store_dir), "--checkpoint-every", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    ckpt = store_dir / "checkpoints" / f"{case.key}.npz"
    reader = Checkpoint(ckpt, identity={"key": case.key, "solver": case.solver_name,
                                        "solver_version": case.cls.version})
    deadline = time.time() + 300
    while not ckpt.exists():
        assert time.time() < deadline and proc.poll() is None, "no periodic save"
        time.sleep(0.02)
    periodic = reader.load()[1]["step"]
    t0 = time.time()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "aborted" in err
    assert time.time() - t0 < 10, "it waited for the run to end"
    assert not ResultStore(store_dir).has(case.key), "an interrupted run is no result"
    assert reader.load()[1]["step"] > periodic, "the state at the interrupt was not saved"
    alive = [p for p in os.listdir("/proc") if p.isdigit()
             and str(store_dir).encode() in _cmdline(p)]
    assert not alive, "a run's child outlived the study"


def _cmdline(pid: str) -> bytes:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read()
    except OSError:
        return b""


def test_a_signal_waits_for_the_step_only_while_the_march_polls(tmp_path):
    """While a march polls, SIGTERM asks it to save and stop at its step's end; once it has
    said the march is over (its post-processing follows), the signal stops at once."""
    from cavitybench.api.checkpoint import terminate_gracefully

    ck = Checkpoint(tmp_path / "c.npz", interval_s=1e9)
    assert not ck.due()
    terminate_gracefully(signal.SIGTERM)  # returns: the march will save, then stop
    assert ck.stop_requested == signal.SIGTERM and ck.due()
    with pytest.raises(SystemExit) as stop:
        ck.save({"x": np.zeros(1)}, {})
    assert stop.value.code == 143 and ck.path.exists()

    ck = Checkpoint(tmp_path / "d.npz", interval_s=1e9)
    ck.due()
    ck.end_of_march()
    with pytest.raises(SystemExit) as stop:
        terminate_gracefully(signal.SIGTERM)
    assert stop.value.code == 143 and ck.stop_requested is None
    with pytest.raises(KeyboardInterrupt):  # SIGINT stops as Python's default does
        terminate_gracefully(signal.SIGINT)
