"""Running many cases: each in a child process with a hard time limit, locally or on Dask.

Every study (compare, sweep, refine, tradeoff, stability) hands its list of cases to
:func:`run_cases`. A case whose row is in the store is never run again (so an interrupted
study resumes where it stopped, and finished runs are never lost: each lands in the store
atomically the moment it ends). Each remaining case runs in a fresh child process,
``python -m cavitybench.harness.execution CASE.json``, that writes its own row into the store; the
parent enforces the hard time limit (terminate, then kill after a grace period) besides the
solver's cooperative budget, and records a timeout, a crash (signal, exit code, memory error)
as a row of its own, so the study goes on.

Executors:

- ``local`` (default): up to ``jobs`` child processes at once on this machine, whose expected
  peaks together fit in its memory (:class:`MemoryBudget`);
- ``dask``: the same child-process runs submitted as tasks to a Dask distributed scheduler
  (``--executor dask --scheduler ADDRESS``, the optional extra ``cavitybench[dask]``); the
  workers must see the store's directory (one machine, or a shared file system).

Timings taken with several runs in parallel share the machine's cores and memory bandwidth
and are not comparable to serial ones: rows record ``parallel_jobs``.
"""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from cavitybench.analysis.estimate import OFF
from cavitybench.api.checkpoint import DEFAULT_INTERVAL_S
from cavitybench.api.cost import (MEMORY_SHARE, check_affordable, estimate, expected_seconds,
                                  machine_memory_mb)
from cavitybench.api.external import (adopt_orphans, children_of, descendants, die_with_parent,
                                      end_descendants, kill_session)
from cavitybench.api.scene import Scene
from cavitybench.api.solver import Progress, Solution, Status
from cavitybench.base.errors import InputError
from cavitybench.harness import warm
from cavitybench.harness.claims import claimed
from cavitybench.harness.feedback import Feedback, progress_writer, summary_line
from cavitybench.harness.runner import (Case, attach_estimate, companion_cases, make_row,
                                        order_check_case, run_case, wants_estimate)
from cavitybench.harness.store import ResultStore, normalise_row
from cavitybench.plugins.registry import registered_by_hand

#: Seconds between terminate and kill.
GRACE_S = 5.0

#: The children running now (local executor), and whether the study was interrupted: then
#: they are stopped (:func:`_stop_children`) and nothing is recorded of their runs, which a
#: rerun of the study runs again, resuming from their checkpoints.
_running: set = set()
_running_lock = threading.Lock()
_interrupted = threading.Event()


@dataclass
class CaseSpec:
    """A case in plain data (what crosses a process boundary)."""

    solver: str
    scene: dict
    resolution: int | None = None
    options: dict = field(default_factory=dict)
    time_budget: float | None = None
    tags: dict = field(default_factory=dict)

    @classmethod
    def of(cls, case, time_budget=None, **tags) -> CaseSpec:
        tags = {"repeat": case.repeat, **tags}
        if case.start is not None:  # the child reads the fields it starts from in the store
            tags["start"] = case.start
        return cls(case.solver_name, {**case.scene.to_dict(), "name": case.scene.name},
                   case.resolution, dict(case.options), time_budget, tags)

    def case(self):
        data = dict(self.scene)
        name = data.pop("name", "custom")
        return Case(self.solver, Scene.from_dict(data, name=name), self.resolution,
                    self.options, repeat=self.tags.get("repeat", 0),
                    start=self.tags.get("start"))


def _child_main(spec_path: str, store_root: str) -> int:
    """Run one case and write its row into the store (the child process)."""
    with open(spec_path) as fh:
        raw = json.load(fh)
    spec = CaseSpec(**raw)
    case = spec.case()
    extra = {"parallel_jobs": spec.tags.get("parallel_jobs", 1), "limits": _limits(spec)}
    # the parent runs the companions (run_cases): they parallelise and are reused there
    where = os.environ.get(PROGRESS_ENV)
    run_case(case, ResultStore(store_root), force=True,
             progress=Progress(progress_writer(where) if where else None,
                               time_budget=spec.time_budget), row_extra=extra,
             checkpoint_every=spec.tags.get("checkpoint_every", DEFAULT_INTERVAL_S),
             estimate=None)
    return 0


def _failure_row(spec: CaseSpec, status: Status, reason: str, wall: float) -> dict:
    """The row of a run the harness ended (the solver never returned)."""
    case = spec.case()
    sol = Solution.failed(case.solver_name, case.resolution, status, reason, solve_s=wall)
    row = make_row(case, sol)
    row["parallel_jobs"] = spec.tags.get("parallel_jobs", 1)
    row["limits"] = _limits(spec)
    return row


def _limits(spec: CaseSpec) -> dict:
    """The harness limits a run ran under (a failure they caused is retried without them)."""
    return {"hard_timeout": spec.tags.get("hard_timeout"), "time_budget": spec.time_budget,
            "memory_limit_mb": spec.tags.get("memory_limit_mb")}


def run_in_child(spec: CaseSpec, store_root: str, hard_timeout: float | None,
                 memory_limit_mb: float | None = None, force: bool = False) -> dict:
    """Run ``spec`` in a child process; record a failure row if it dies or overruns.

    ``memory_limit_mb`` caps the child's address space (RLIMIT_AS, Linux): an allocation
    beyond it is a MemoryError in the child, recorded as an error row.
    """
    store = ResultStore(store_root)
    key = spec.case().key
    if not force and not spec.tags.get("retry"):  # another study may have finished it
        row = store.finished(key)
        if row is not None:
            return row
    # one process computes a case: another that holds its claim is waited for, and its row
    # reused (:mod:`cavitybench.harness.claims`)
    with claimed(store.root / "claims", key, store.finished) as (_, row):
        if row is not None:
            return {**row, SHARED: True}
        return _run_claimed(spec, store, key, hard_timeout, memory_limit_mb)


#: The mark of a row another process computed while this one waited for it (counted as
#: reused, never stored).
SHARED = "_computed_by_another_process"


def _run_claimed(spec: CaseSpec, store: ResultStore, key: str, hard_timeout: float | None,
                 memory_limit_mb: float | None) -> dict:
    """The body of :func:`run_in_child`, with the case's claim held."""
    store_root = str(store.root)
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as fh:
        json.dump(vars(spec), fh)
        path = fh.name
    _progress_files[key] = f"{path}.progress"  # what the heartbeat reads of the run
    t0 = time.perf_counter()
    env = {**os.environ, "CAVITYBENCH_MEMORY_LIMIT_MB": str(memory_limit_mb or ""),
           PARENT_ENV: str(os.getpid()), PROGRESS_ENV: _progress_files[key]}
    server = warm.server(spec.solver)  # before the lock: it may have to start
    # started under the lock, so that a sweep for orphans (:func:`_end_orphans`) never
    # sees a run child it does not know yet
    with _running_lock:
        proc = _start_child([path, store_root], env, server)
        _running.add(proc)
        if _interrupted.is_set():  # started as the study was being stopped
            proc.terminate()
    try:
        status, err = _wait(proc, hard_timeout)
    finally:
        with _running_lock:
            _running.discard(proc)
        kill_session(proc.pid)  # nothing the run started outlives it
        _end_orphans()
        os.unlink(path)
        try:
            os.unlink(_progress_files.pop(key))
        except (KeyError, FileNotFoundError):
            pass
    wall = time.perf_counter() - t0
    row = store.get(key)
    if row is None and _interrupted.is_set():
        return None  # stopped by the interrupt: not a result, and its checkpoint is kept
    if status == Status.TIMEOUT:
        row = _failure_row(spec, Status.TIMEOUT, f"hard time limit {hard_timeout:g} s: "
                           "terminated", wall)
        store.write(row)
        row = normalise_row(row)
    elif row is None:
        last = err.strip().splitlines()[-1] if err.strip() else ""
        code = proc.returncode
        why = (f"child killed by signal {-code}" if code is not None and code < 0
               else f"child exited with code {code}")
        if "MemoryError" in err:
            why += " (MemoryError)"
        row = _failure_row(spec, Status.ERROR, f"{why}: {last}"[:500], wall)
        store.write(row)
        row = normalise_row(row)
    return row


def _start_child(argv: list[str], env: dict, server=None):
    """A run child for ``argv``: forked by this process's warm ``server``
    (:mod:`cavitybench.harness.warm`), or a fresh interpreter where there is none.

    The child leads a session of its own: the external programs it starts (in process
    groups of their own) stay in it, and end with it
    (:func:`cavitybench.api.external.kill_session`). A cold child runs with ``-P``: the
    current folder does not come first on its path, so it runs the installed cavitybench,
    never a ``cavitybench/`` folder wherever the user happens to be.
    """
    if server is not None:
        try:
            return server.start(argv, env)
        except OSError:  # the server ended under us: this run starts cold
            pass
    return subprocess.Popen([sys.executable, "-P", "-m", "cavitybench.harness.execution", *argv],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=env)


#: The environment variable that tells a run child its parent's pid (:func:`die_with_parent`).
PARENT_ENV = "CAVITYBENCH_PARENT_PID"

#: The environment variable naming the file a run child keeps its last progress report in
#: (:func:`cavitybench.harness.feedback.progress_writer`).
PROGRESS_ENV = "CAVITYBENCH_PROGRESS_FILE"

#: Run key -> the progress file of its child while it runs.
_progress_files: dict = {}

#: The children this process had when it began to adopt orphans (None: it does not adopt).
_adopted_from: set | None = None


def adopt_run_orphans() -> None:
    """Make this study process a subreaper for its runs (:func:`cavitybench.api.external.
    adopt_orphans`), once: a daemon a run started, whose run child was killed, becomes
    its child, and :func:`_end_orphans` ends it when that run has ended. Children it
    already had are left alone."""
    global _adopted_from
    if _adopted_from is None and adopt_orphans():
        _adopted_from = set(children_of(os.getpid()))


def _end_orphans() -> None:
    """SIGKILL the orphans this process adopted: its children that are no run child of its
    own, were not there when it began to adopt, and live in another session than its own
    (a helper it started itself, such as multiprocessing's resource tracker, shares it)."""
    if _adopted_from is None:
        return
    mine = os.getsid(0)
    with _running_lock:
        ours = {p.pid for p in _running}
        for pid in children_of(os.getpid()):
            try:
                foreign = os.getsid(pid) != mine
            except OSError:
                continue
            if foreign and pid not in ours and pid not in _adopted_from:
                for victim in [*descendants(pid), pid]:
                    try:
                        os.kill(victim, signal.SIGKILL)
                    except (ProcessLookupError, PermissionError):
                        pass
                try:
                    os.waitpid(pid, 0)
                except ChildProcessError:
                    pass


def _wait(proc: subprocess.Popen, hard_timeout: float | None) -> tuple[str, str]:
    """Wait for the child (reading its stderr so a full pipe cannot block it)."""
    try:
        _, err = proc.communicate(timeout=hard_timeout)
        return "done", err or ""
    except subprocess.TimeoutExpired:
        proc.terminate()
        try:
            _, err = proc.communicate(timeout=GRACE_S)
        except subprocess.TimeoutExpired:
            kill_session(proc.pid)  # the child and whatever it started (they hold the pipe)
            _, err = proc.communicate()
        return "timeout", err or ""


def run_cases(cases: list, store: ResultStore, *, jobs: int = 1, executor: str = "local",
              scheduler: str | None = None, hard_timeout: float | None = None,
              time_budget: float | None = None, force: bool = False, desc: str = "runs",
              in_process: bool = False, memory_limit_mb: float | None = None,
              allow_large: bool = False,
              checkpoint_every: float | None = DEFAULT_INTERVAL_S,
              estimate: bool | None = True, quiet: bool = False) -> dict:
    """Run every case not yet in the store; returns {key: row} for all of them.

    With ``estimate`` (the default), every converged steady row that lacks its
    discretisation estimate, reused or new, gets it from its companion run
    (:mod:`cavitybench.analysis.estimate`): the companions run afterwards, in the same way
    and under the same limits, and are stored as runs of their own.

    Before any run, every case to run is checked against the machine's memory by its
    solver's cost model (:func:`cavitybench.api.cost.check_affordable`; ``allow_large`` skips
    that); the runs go longest-expected first when several run at once (the makespan), and the
    progress estimate weighs each run by its expected cost.

    Parameters
    ----------
    cases : list of cavitybench.harness.runner.Case
    store : ResultStore
    jobs : int
        Child processes at once (local executor).
    executor : {"local", "dask"}
    scheduler : str
        Dask scheduler address (``tcp://host:port``), for ``executor="dask"``.
    hard_timeout : float
        Seconds after which a child is terminated (then killed); the run is a timeout row.
    memory_limit_mb : float
        Address-space cap of each child (local executor).
    time_budget : float
        The solver's cooperative budget (status timeout, with the state it reached).
    checkpoint_every : float
        Seconds between the checkpoints of a marching run (:mod:`cavitybench.api.checkpoint`):
        a run killed or timed out resumes from its last one when it runs again.
    in_process : bool
        Run in this process (no isolation, no hard limit): for debugging. Solvers registered
        by hand (:func:`cavitybench.plugins.registry.register_solver`) always run here.
    estimate : bool or None
        Estimate every steady run's discretisation error from a companion run (False: the
        rows run now say the estimate is off; None: rows as they come, as for the
        companions themselves).
    quiet : bool
        No line per run and no summary line: for a study that prints its own line per run
        (the onset search). A long run's heartbeat stays.
    """
    if jobs < 1:
        raise InputError("--jobs", jobs, "an integer >= 1")
    if executor not in ("local", "dask"):
        raise InputError("--executor", executor, "'local' or 'dask'")
    rows, todo, retried = _reusable(cases, store, force, hard_timeout, time_budget,
                                    memory_limit_mb)
    reused = dict(rows)
    check_affordable(todo, allow_large)
    if jobs > 1:  # longest first: the last runs to start are the short ones
        todo = start_order(todo)

    # solvers registered by hand exist in this process only: they run here
    here = [c for c in todo if in_process or registered_by_hand(c.solver_name)]
    todo = [c for c in todo if c not in here]
    parallel = jobs if executor == "local" else max(jobs, 1)
    specs = [CaseSpec.of(c, time_budget, parallel_jobs=parallel, hard_timeout=hard_timeout,
                         memory_limit_mb=memory_limit_mb, retry=c.key in retried,
                         checkpoint_every=checkpoint_every)
             for c in todo]
    bar = Feedback(desc, here + todo, rows, progress_of=_progress_files.get, quiet=quiet)
    try:
        rows.update(_run_here(here, store, bar, time_budget, checkpoint_every))
        if todo and executor == "dask":
            rows.update(_run_dask(todo, specs, store, scheduler, hard_timeout, bar, force))
        elif todo:
            rows.update(_run_local(todo, specs, store, jobs, hard_timeout, bar,
                                   memory_limit_mb, force))
    finally:
        bar.close()
    for key, row in list(rows.items()):  # computed by another process while we waited
        if row is not None and row.pop(SHARED, False):
            reused[key] = row
    if not quiet:
        print(summary_line(desc, rows, reused, retried), file=sys.stderr)
    limits = dict(jobs=jobs, executor=executor, scheduler=scheduler, hard_timeout=hard_timeout,
                  time_budget=time_budget, in_process=in_process,
                  memory_limit_mb=memory_limit_mb, allow_large=allow_large,
                  checkpoint_every=checkpoint_every)
    rows.update(_estimated(estimate, cases, rows, reused, store, desc, force, limits))
    return rows


def _estimated(estimate, cases, rows, reused, store, desc, force, limits) -> dict:
    """The rows whose error estimate changes: gained (``estimate`` True), said to be off
    (False), none (None)."""
    if estimate:
        return _with_estimates(cases, rows, store, desc, force, limits)
    if estimate is False:
        return _estimate_off(cases, rows, reused, store)
    return {}


def _with_estimates(cases: list, rows: dict, store: ResultStore, desc: str, force: bool,
                    limits: dict) -> dict:
    """{key: row} of the rows that gain their discretisation estimate, written back: the
    companions of the cases whose rows lack one, run (or reused) as cases of their own."""
    need = {c.key: c for c in cases if c.key in rows and wants_estimate(c, rows[c.key])}
    if not need:
        return {}
    # each stage runs, as cases of their own, the next companions of the rows whose last
    # one failed (companion_cases: h x 2, then h x 4/3, then another realisation)
    ladders = {k: companion_cases(c, store=store) for k, c in need.items()}
    tried = {k: [] for k in need}
    coarse, pending = {}, set(need)
    for stage in range(max(map(len, ladders.values()))):
        todo = {k: ladders[k][stage] for k in need if k in pending and stage < len(ladders[k])}
        if not todo:
            break
        what = "" if stage == 0 else ", another realisation" if any(
            c.repeat for c in todo.values()) else ", finer"
        coarse.update(_companion_rows(list(todo.values()), {**rows, **coarse}, store,
                                      f"{desc} (error estimates{what})", force, limits))
        for k, c in todo.items():
            tried[k].append(c)
        pending = {k for k, c in todo.items() if coarse[c.key]["status"] != Status.CONVERGED}
    chosen = {k: tried[k][-1] for k in need}
    # the companions' companions, whose runs check the order the bars assume
    checks = {k: order_check_case(need[k], c, store) for k, c in chosen.items()
              if coarse[c.key]["status"] == Status.CONVERGED}
    checks = {k: c for k, c in checks.items() if c is not None}
    coarse.update(_companion_rows(list(checks.values()), {**rows, **coarse}, store,
                                  f"{desc} (error estimates, order checks)", force, limits))
    out = {}
    for key, case in need.items():
        comp = chosen[key]
        check = coarse[checks[key].key] if key in checks else None
        spent = sum(coarse[c.key].get("wall_s") or 0.0
                    for c in (*tried[key], checks.get(key)) if c is not None)
        row = attach_estimate(case, rows[key], coarse[comp.key], reused=comp.key in rows,
                              tried=[c.resolution for c in tried[key]], coarsest=check,
                              spent_s=spent)
        store.write(row)
        out[key] = normalise_row(row)
    return out


def _companion_rows(companions: list, known: dict, store, desc: str, force: bool,
                    limits: dict) -> dict:
    """{key: row} of the companions: those among ``known`` rows as they are, the rest run."""
    out = {c.key: known[c.key] for c in companions if c.key in known}
    todo = [c for c in companions if c.key not in out]
    if todo:
        out.update(run_cases(todo, store, desc=desc, force=force, estimate=None, **limits))
    return out


def _estimate_off(cases: list, rows: dict, reused: dict, store: ResultStore) -> dict:
    """The rows run now without an estimate say so (a reused row stays as stored)."""
    out = {}
    for case in cases:
        row = rows.get(case.key)
        if row is not None and case.key not in reused and "discretisation" not in row:
            row = {**row, "discretisation": {"status": OFF}}
            store.write(row)
            out[case.key] = normalise_row(row)
    return out


def start_order(cases: list) -> list:
    """``cases`` in the order parallel runs start them: the longest expected first, so that
    the last to start are short; at an equal expected time the higher Ra first, since a
    march takes more steps at a higher Ra and the cost models leave that out."""
    return sorted(cases, key=lambda c: (expected_seconds(c), float(c.scene.ra)), reverse=True)


def _reusable(cases: list, store, force: bool, hard_timeout, time_budget, memory_limit_mb):
    """(rows the store already has, cases to run, keys to retry) of ``cases``, each key once;
    a stored row that a harness limit caused is retried when that limit is lifted now."""
    rows, todo, seen, retried = {}, [], set(), set()
    stored = {} if force else store.finished_rows([case.key for case in cases])
    for case in cases:
        if case.key in seen:
            continue
        seen.add(case.key)
        row = stored.get(case.key)
        if row is not None and not _lifted(row, hard_timeout, time_budget, memory_limit_mb):
            rows[case.key] = row
        else:
            if row is not None:
                retried.add(case.key)
            todo.append(case)
    return rows, todo, retried


def _run_here(cases: list, store, bar, time_budget, checkpoint_every) -> dict:
    """Run ``cases`` in this process (no isolation): solvers registered by hand, debugging."""
    rows = {}
    for case in cases:
        bar.started(case)
        row, _, _ = run_case(case, store, force=True, progress=Progress(time_budget=time_budget),
                             checkpoint_every=checkpoint_every, estimate=None)
        rows[case.key] = row
        bar.done(case, row)
    return rows


def _lifted(row: dict, hard_timeout, time_budget, memory_limit_mb) -> bool:
    """Whether a stored failure was caused by a harness limit that is now lifted or raised
    (such a row is retried; any other stored row is reused)."""
    limits = row.get("limits") or {}
    checks = (("hard_timeout", hard_timeout, row["status"] == Status.TIMEOUT
               and "hard time limit" in (row.get("reason") or "")),
              ("time_budget", time_budget, row["status"] == Status.TIMEOUT
               and "time budget" in (row.get("reason") or "")),
              ("memory_limit_mb", memory_limit_mb, row["status"] == Status.ERROR
               and "MemoryError" in (row.get("reason") or "")))
    for name, now, caused in checks:
        if caused and (now is None or limits.get(name) is None or now > limits[name]):
            return True
    return False


def _run_local(todo, specs, store, jobs, hard_timeout, bar, memory_limit_mb=None,
               force=False) -> dict:
    # a thread pool: only for --jobs > 1
    from concurrent.futures import ThreadPoolExecutor, as_completed

    # threads only wait on child processes: the work happens in the children
    out = {}
    _interrupted.clear()
    adopt_run_orphans()

    budget = MemoryBudget(MEMORY_SHARE * machine_memory_mb())

    def run(case, spec):
        need = memory_request_mb(case)
        with budget.held(need if memory_limit_mb is None else min(need, memory_limit_mb)):
            bar.started(case)
            try:
                return run_in_child(spec, str(store.root), hard_timeout, memory_limit_mb, force)
            finally:
                bar.stopped(case)

    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(run, case, spec): case for case, spec in zip(todo, specs)}
        try:
            for fut in as_completed(futures):
                case = futures[fut]
                out[case.key] = fut.result()
                bar.done(case, out[case.key])
        except KeyboardInterrupt:  # Ctrl-C: stop the runs (they save their state), then go
            for fut in futures:
                fut.cancel()
            _stop_children()
            raise
    return out


class MemoryBudget:
    """The memory the local runs at once may hold together, in MB: each run takes its
    expected peak (:func:`memory_request_mb`) and waits while the others hold the rest; a run
    larger than the whole budget takes all of it and runs alone. The local counterpart of the
    Dask resource :data:`MEMORY_RESOURCE`."""

    def __init__(self, total_mb: float):
        self.total = self.free = total_mb
        self._changed = threading.Condition()

    @contextmanager
    def held(self, mb: float):
        mb = min(mb, self.total)
        with self._changed:
            self._changed.wait_for(lambda: self.free >= mb)
            self.free -= mb
        try:
            yield
        finally:
            with self._changed:
                self.free += mb
                self._changed.notify_all()


def _stop_children() -> None:
    """Stop every running child: SIGTERM (a checkpointing march saves at the end of its
    step, :func:`cavitybench.api.checkpoint.terminate_gracefully`), then SIGKILL to whatever is
    left after :data:`GRACE_S`."""
    with _running_lock:  # a child registered from now on is stopped as it starts
        _interrupted.set()
        procs = list(_running)
    for proc in procs:
        try:
            proc.terminate()
        except ProcessLookupError:
            pass
    deadline = time.monotonic() + GRACE_S
    for proc in procs:
        try:
            proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            kill_session(proc.pid)


#: The Dask worker resource that holds memory, in MB (``dask worker --resources
#: memory_mb=N``): each run asks for its expected peak from its solver's cost model.
MEMORY_RESOURCE = "memory_mb"

#: What a run asks for when its solver declares no cost model (an external program), MB.
UNMODELLED_MB = 1000.0


def memory_request_mb(case) -> float:
    """The memory a run declares to the Dask scheduler: its cost model's expected peak."""
    est = estimate(case)
    return UNMODELLED_MB if est is None else float(est[0])


#: Tasks in flight on a Dask cluster: this many per worker thread, at least
#: DASK_WINDOW_MIN; the others are submitted as those finish.
DASK_WINDOW_PER_THREAD = 4
DASK_WINDOW_MIN = 64


def _run_dask(todo, specs, store, scheduler, hard_timeout, bar, force=False) -> dict:
    """The runs as tasks on a Dask cluster, a window of :data:`DASK_WINDOW_PER_THREAD` per
    worker thread in flight at a time. Where the workers declare the resource
    :data:`MEMORY_RESOURCE`, each task asks for its run's expected memory, so that a worker
    never takes more runs at once than it holds; a run larger than every worker is refused
    before any is submitted. A task whose worker dies is run again by the scheduler on
    another: the claim of the dead worker's run is taken over, and a row it finished is
    reused (:func:`run_in_child`)."""
    try:
        from distributed import Client, as_completed  # Dask: only with --executor dask
    except ImportError:
        raise InputError("--executor", "dask", "installed with the extra: pip install "
                         "'cavitybench[dask]'") from None
    if not scheduler:
        raise InputError("--scheduler", scheduler, "a Dask scheduler address (tcp://host:port)")
    out = {}
    client = Client(scheduler)
    try:
        workers = list(client.scheduler_info()["workers"].values())
        held = [w.get("resources", {}).get(MEMORY_RESOURCE) for w in workers]
        declared = bool(held) and all(h is not None for h in held)
        if not declared:
            print(f"cavitybench: the Dask workers do not declare their memory (dask worker "
                  f"--resources {MEMORY_RESOURCE}=MB): runs are placed by thread count only",
                  file=sys.stderr)
        needs = [memory_request_mb(case) if declared else None for case in todo]
        for case, need in zip(todo, needs):  # every run checked before any is submitted
            if need is not None and need > max(held):
                raise InputError("--resolution", f"{case.solver_name}={case.resolution}",
                                 f"a run whose expected {need:.0f} MB fits on a worker: the "
                                 f"largest declares {max(held):.0f} MB")
        # a window of tasks in flight, not all of them: the scheduler then holds O(workers)
        # tasks whatever the campaign's size (docs/scaling.md)
        threads = sum(w.get("nthreads", 1) for w in workers)
        waiting, futures = iter(zip(todo, specs, needs)), {}
        root = str(Path(store.root).resolve())

        def submit_next():
            item = next(waiting, None)
            if item is None:
                return None
            case, spec, need = item
            extra = {} if need is None else {"resources": {MEMORY_RESOURCE: need}}
            fut = client.submit(run_in_child, spec, root, hard_timeout, None, force,
                                pure=False, **extra)
            futures[fut] = case
            return fut

        first = [submit_next() for _ in range(max(DASK_WINDOW_PER_THREAD * threads,
                                                  DASK_WINDOW_MIN))]
        running = as_completed([f for f in first if f is not None])
        for fut in running:
            case = futures.pop(fut)
            out[case.key] = fut.result()
            bar.done(case, out[case.key])
            nxt = submit_next()
            if nxt is not None:
                running.add(nxt)
    finally:
        client.close()
    return out


def _apply_memory_limit() -> None:
    """Cap this (child) process's address space, before the heavy imports."""
    mb = os.environ.get("CAVITYBENCH_MEMORY_LIMIT_MB")
    if mb:
        limit = int(float(mb) * 1024 * 1024)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def child_process(spec_path: str, store_root: str, parent: int | None = None) -> int:
    """The body of a run child, cold (``python -m cavitybench.harness.execution``) or forked
    warm (:mod:`cavitybench.harness.warm`): its signals, lifetime and limits, then the run.
    ``parent``: the process whose end ends this one (the study, or the warm server)."""
    from cavitybench.api.checkpoint import terminate_gracefully
    from cavitybench.harness.startup import defer_unused_numpy_submodules, freeze_at_exit

    # SIGTERM (the hard time limit) ends the child; a checkpointing march saves first
    signal.signal(signal.SIGTERM, terminate_gracefully)
    # the run ends with its study, even one killed with SIGKILL, and its descendants with it,
    # daemons included (they are adopted here and ended at the end)
    if parent is not None:
        die_with_parent(parent)
    adopt_orphans()
    defer_unused_numpy_submodules()
    freeze_at_exit()
    _apply_memory_limit()
    try:
        return _child_main(spec_path, store_root)
    finally:
        end_descendants()


if __name__ == "__main__":  # the cold child process
    # here, not at the top: a module that imports this one does not start a child
    sys.exit(child_process(sys.argv[1], sys.argv[2],
                           int(os.environ[PARENT_ENV]) if os.environ.get(PARENT_ENV) else None))
