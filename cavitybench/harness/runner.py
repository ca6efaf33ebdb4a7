"""Run one case (solver x scene x resolution x options) and turn it into a tidy row.

A run never raises for numerical trouble: an exception inside the solver becomes a row with
status ``error`` and the message; an unsupported scene becomes ``skipped`` with the reason.
Bad input (unknown solver, resolution below the minimum, bad options) does raise
:class:`~cavitybench.base.errors.InputError`, before anything runs.
"""

from __future__ import annotations

import functools
import math
import os
import platform
import random
import resource
import time
import traceback
from datetime import datetime, timezone

import numpy as np

from cavitybench import __version__
from cavitybench.analysis.estimate import (ESTIMATE_VERSION, OFF, combine, discretisation_errors,
                                           growth_rates, own_uncertainty, resolution_verdict,
                                           stale)
from cavitybench.analysis.literature import onset_anchor
from cavitybench.analysis.reference import reference_for
from cavitybench.analysis.stability import physical_verdict
from cavitybench.analysis.uncertainty import run_uncertainty, verdict
from cavitybench.api import external
from cavitybench.api.arrays import solution_arrays
from cavitybench.api.checkpoint import DEFAULT_INTERVAL_S, Checkpoint
from cavitybench.api.fields import TensorGridFields
from cavitybench.api.metrics import compute_metrics, metric_names
from cavitybench.api.scene import Scene
from cavitybench.api.solver import Progress, Solution, Status
from cavitybench.harness.store import (ROW_LAYOUT_VERSION, ResultStore, normalise_row, plain,
                                       run_key)
from cavitybench.plugins import registry


def _peak_rss_reset() -> bool:
    """Reset the kernel's peak-RSS mark (Linux); False where that is not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def _peak_rss_mb() -> float | None:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    try:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    except Exception:  # pragma: no cover
        return None


def machine_info() -> dict:
    """The machine and software a run's timings were taken on."""
    return {**_machine_facts(), "omp_num_threads": os.environ.get("OMP_NUM_THREADS", "")}


@functools.cache
def _machine_facts() -> dict:
    """What does not change while a process lives, read once: ``platform.platform()`` reads
    the interpreter's binary for its C library (ms per run otherwise)."""
    import scipy  # SciPy loads on first use (start-up: tests/test_startup.py)

    return {
        "machine": platform.node(),
        "platform": platform.platform(),
        "processor": platform.machine(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "blas": _blas_name(),
    }


def _blas_name() -> str:
    """The BLAS numpy links (recorded with every timing)."""
    try:
        cfg = np.show_config(mode="dicts")
        blas = cfg["Build Dependencies"]["blas"]
        return f"{blas.get('name', '?')} {blas.get('version', '')}".strip()
    except Exception:  # pragma: no cover - older numpy
        return "unknown"


class Case:
    """A resolved case: everything that determines one run, validated."""

    def __init__(self, solver: str, scene: Scene, resolution: int | None = None,
                 options: dict | None = None, repeat: int = 0, start: str | None = None,
                 start_fields=None):
        cls = registry.get_solver_class(solver)
        self.solver_name = solver
        self.cls = cls
        self.scene = scene
        self.resolution = cls.check_resolution(
            cls.resolution_for(scene) if resolution is None else resolution)
        self.options = cls.resolve_options(options)
        self.repeat = int(repeat)
        # the key of the run whose fields this one starts from (a started companion), and
        # those fields where the caller holds them; else they are read from the store
        self.start, self.start_fields = start, start_fields
        self.key = run_key(solver, cls.version, self.resolution, cls.key_options(self.options),
                           scene.key(), self.repeat, start)

    @property
    def seed(self) -> int:
        """The seed of every random draw of this run: a function of its key, so a run is a
        pure function of its key (and a repeat, whose key differs, a new sample)."""
        return seed_from_key(self.key)


def seed_from_key(key: str) -> int:
    """A 32-bit seed from a run key (its first eight hex digits)."""
    return int(key[:8], 16)


def seed_global_generators(seed: int) -> None:
    """Seed the generators libraries draw from without taking a seed (NumPy's legacy global
    generator: pyamg's spectral-radius estimate draws from it; Python's ``random``)."""
    np.random.seed(seed)
    random.seed(seed)


#: CPU seconds a forked run child's server spent on the start-up and imports the child found
#: done (:mod:`cavitybench.harness.warm`): counted as this process's, so that
#: ``process_cpu_s`` stays the whole process's figure a cold child reports.
INHERITED_CPU_S = 0.0


def _cpu_s() -> tuple[float, float]:
    """(this process's CPU seconds, its reaped children's), user + system."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return INHERITED_CPU_S + me.ru_utime + me.ru_stime, kids.ru_utime + kids.ru_stime


def solve_case(case: Case, progress: Progress | None = None) -> tuple[Solution, float | None]:
    """Run the solver; never raises for a failure inside it. Returns (solution, peak MB).

    The run's peak memory is this process's peak resident set during the solve plus the
    largest of the programs the solver ran through :mod:`cavitybench.api.external` (the Python
    side holds its memory while it waits for them). Its CPU time (``run.extra
    ["cpu_s"]``) is this process's and its children's over the solve; ``process_cpu_s``
    adds what this process spent before (its imports), the whole-process figure that a
    comparison with another code's whole process needs.
    """
    progress = progress or Progress()
    solver = case.cls()
    why = solver.why_not(case.scene)
    if why:
        return Solution.failed(case.solver_name, case.resolution, Status.SKIPPED, why), None
    exact_peak = _peak_rss_reset()
    external.reset_accounts()
    seed_global_generators(case.seed)  # nothing drawn before this run counts
    progress.seed, progress.repeat = case.seed, case.repeat
    cpu0 = _cpu_s()
    t0 = time.perf_counter()
    try:
        with np.errstate(all="ignore"):
            solution = solver.solve(case.scene, case.resolution, dict(case.options), progress)
    except MemoryError:
        solution = Solution.failed(case.solver_name, case.resolution, Status.ERROR,
                                   "MemoryError", solve_s=time.perf_counter() - t0)
    except Exception as exc:
        last = traceback.format_exception_only(type(exc), exc)[-1].strip()
        if any(s in last for s in NATIVE_OUT_OF_MEMORY):
            # named so that a raised memory limit retries it (execution._lifted)
            last = f"MemoryError ({last})"
        solution = Solution.failed(case.solver_name, case.resolution, Status.ERROR, last,
                                   solve_s=time.perf_counter() - t0)
    cpu1 = _cpu_s()
    programs = external.accounted()
    extra = solution.run.extra
    extra["cpu_s"] = (cpu1[0] - cpu0[0]) + (cpu1[1] - cpu0[1])
    extra["process_cpu_s"] = cpu1[0] + (cpu1[1] - cpu0[1])
    if programs["programs"]:
        extra["programs"] = programs
    peak = _peak_rss_mb()
    if solution.run.peak_memory_mb is None and exact_peak and peak is not None:
        solution.run.peak_memory_mb = peak + programs["peak_rss_mb"]
    return solution, solution.run.peak_memory_mb


#: What a native library raises when an allocation fails, other than MemoryError: the run ran
#: out of memory all the same (SuperLU: RuntimeError "SUPERLU_MALLOC fails for buf in
#: intCalloc()", met under a memory limit).
NATIVE_OUT_OF_MEMORY = ("SUPERLU_MALLOC fails",)


def h_eff(unknowns: int | None, aspect: float) -> float | None:
    """The effective mesh size sqrt(A / N) of a run with N unknowns per scalar field in a
    cavity of aspect ratio A: the spacing of a uniform grid with as many points, so that
    refinement studies put every solver on one axis (1 / sqrt(N) in the square)."""
    if not unknowns:
        return None
    return math.sqrt(aspect / unknowns)


def make_row(case: Case, solution: Solution) -> dict:
    """The tidy row of a run."""
    metrics = compute_metrics(solution, case.scene.aspect) if solution.fields is not None or \
        solution.nu_hot_mean is not None else {k: None for k in metric_names()}
    run = solution.run
    row = {
        "key": case.key,
        "schema_version": ROW_LAYOUT_VERSION,
        "cavitybench_version": __version__,
        "solver": case.solver_name,
        "solver_version": case.cls.version,
        "resolution": case.resolution,
        "unknowns": solution.unknowns,
        "h_eff": h_eff(solution.unknowns, case.scene.aspect),
        "options": case.options,
        "repeat": case.repeat,
        "start": case.start,
        "seed": case.seed,
        "scene_name": case.scene.name,
        "scene": case.scene.key_dict(),
        "ra": case.scene.ra,
        "pr": case.scene.pr,
        "aspect": case.scene.aspect,
        "horizontal_walls": case.scene.horizontal_walls,
        "mode": case.scene.mode,
        "status": Status(run.status).value,
        "reason": run.reason,
        "steps": run.steps,
        "residual": plain(run.residual),
        "residual_kind": run.residual_kind,
        "t_final": plain(run.t_final),
        "setup_s": run.setup_s,
        "warmup_s": run.warmup_s,
        "solve_s": run.solve_s,
        "wall_s": run.setup_s + run.warmup_s + run.solve_s,
        "peak_memory_mb": plain(run.peak_memory_mb),
        "cpu_s": plain(run.extra.get("cpu_s")),
        "process_cpu_s": plain(run.extra.get("process_cpu_s")),
        "run_extra": run.extra,
        "uncertainty": {k: plain(v) for k, v in solution.uncertainty.items()},
        "uncertainty_kind": dict(solution.uncertainty_kind),
        "timestamp": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    row.update({k: plain(v) for k, v in metrics.items()})
    if "cycle" in case.scene.outputs and case.scene.mode == "transient":
        _cycle_fields(row, solution, case.scene.cycle_tol)
    leading = (run.extra.get("eigenvalues") or {}).get("leading")
    row["growth_rate"] = None if leading is None else float(leading[0])
    row["frequency"] = None if leading is None else abs(float(leading[1]))
    row.update(machine_info())
    return row


#: What the uncertainty of a limit cycle's values is.
CYCLE_KIND = "k x standard error of the mean over the settled cycles (Student-t, 95 %)"


def _cycle_fields(row: dict, solution: Solution, tol: float) -> None:
    """The limit cycle of a transient run that asks for it (issue 33), from its hot-wall Nu
    history by the one criterion (:func:`cavitybench.numerics.periodic.limit_cycle`):
    ``cycle_frequency`` (angular, alpha / L^2), ``cycle_amplitude`` (half the peak-to-peak)
    and ``nu_hot_mean`` as the mean over whole cycles, each with its spread over cycles. A
    run that ended at t_end without settling becomes ``not_periodic``, with the reason."""
    from cavitybench.numerics.periodic import limit_cycle

    hist = solution.history
    found = None if hist is None else limit_cycle(hist.t, hist.nu_hot, tol=tol)
    row["cycle_status"] = None if found is None else found.status
    for name in ("cycle_frequency", "cycle_amplitude", "cycle_settled_at", "cycle_cycles"):
        row[name] = None
    if found is not None and found.periodic:
        row.update(cycle_frequency=found.frequency, cycle_amplitude=found.amplitude,
                   cycle_settled_at=found.settled_at, cycle_cycles=found.settled_cycles,
                   nu_hot_mean=found.mean)
        for name, u in (("cycle_frequency", found.frequency_u),
                        ("cycle_amplitude", found.amplitude_u), ("nu_hot_mean", found.mean_u)):
            row["uncertainty"][name] = u
            row["uncertainty_kind"][name] = CYCLE_KIND
    elif row["status"] == Status.CONVERGED.value:
        why = "no history" if found is None else f"{found.status}: {found.reason}"
        row["status"] = Status.NOT_PERIODIC.value
        row["reason"] = f"{row['reason']}; no limit cycle ({why})" if row["reason"] else \
            f"no limit cycle ({why})"


def run_case(case: Case, store: ResultStore | None = None, force: bool = False,
             progress: Progress | None = None, row_extra: dict | None = None,
             checkpoint_every: float | None = DEFAULT_INTERVAL_S,
             estimate: bool | None = True) -> tuple[dict, Solution | None, bool]:
    """Run a case, or reuse its stored row.

    A run into a store checkpoints (:mod:`cavitybench.api.checkpoint`: a solver that marches saves
    its state every ``checkpoint_every`` seconds, None for only at a timeout, and resumes from
    it when the case is run again); the checkpoint is removed once the row of a run that did
    not time out is stored.

    With ``estimate`` (the default), a converged steady run also gets the discretisation
    error of every metric from its companion run (:mod:`cavitybench.analysis.estimate`),
    itself a stored run; a stored row without one gets it when reused. With False, the row
    says that the estimate was turned off; with None it is left as it comes (a companion).

    Returns
    -------
    row, solution, reused : the tidy row; the Solution (None when reused); whether the row came
    from the store.
    """
    if store is not None and not force:
        row = store.finished(case.key)  # reused only with its arrays verified
        if row is not None:
            if estimate and wants_estimate(case, row):
                row = add_estimate(case, row, store, checkpoint_every)
                store.write(row)  # its arrays stay as they are
            return row, None, True
    progress = progress or Progress()
    if store is not None:
        progress.checkpoint = Checkpoint(
            store.root / "checkpoints" / f"{case.key}.npz", checkpoint_every,
            identity={"key": case.key, "solver": case.solver_name,
                      "solver_version": case.cls.version})
    progress.start = start_fields(case, store)
    if case.start is not None and progress.start is None:
        solution = Solution.failed(case.solver_name, case.resolution, Status.ERROR,
                                   f"no stored fields of the run {case.start} it starts from")
    else:
        solution, _ = solve_case(case, progress)
    row = make_row(case, solution)
    row.update(row_extra or {})
    if estimate is False:
        row["discretisation"] = {"status": OFF}
    elif estimate and wants_estimate(case, row):
        row = add_estimate(case, row, store, checkpoint_every, progress.time_budget,
                           fields=solution.fields)
    if store is not None:
        arrays = solution_arrays(case.scene, solution)
        row["has_arrays"] = bool(arrays)
        row = store.write(row, arrays)
        if Status(solution.run.status) != Status.TIMEOUT:
            progress.checkpoint.discard()
    return normalise_row(row), solution, False


def start_fields(case: Case, store: ResultStore | None):
    """The fields ``case`` starts from (:attr:`Case.start`): those it carries, else the start
    run's stored ones; None for a run that starts from its solver's own initial state, or
    where they are not found."""
    if case.start is None:
        return None
    if case.start_fields is not None:
        return case.start_fields
    return _stored_fields(store, case.start)


def _stored_fields(store: ResultStore | None, key: str):
    """The solver's own fields stored with the run ``key``, or None."""
    return None if store is None else TensorGridFields.from_arrays(store.arrays(key))


def wants_estimate(case: Case, row: dict) -> bool:
    """Whether a row lacks the discretisation estimate it can have, or has an older one: a
    converged steady run whose solver has a coarser companion resolution."""
    return (("discretisation" not in row or stale(row)) and row["status"] == Status.CONVERGED
            and case.scene.mode == "steady"
            and case.cls.companion_resolution(case.resolution) is not None)


def companion_case(case: Case, fields=None, store: ResultStore | None = None) -> Case:
    """The run whose difference from ``case`` estimates its discretisation error first: at the
    solver's :meth:`~cavitybench.api.solver.Solver.companion_resolution` (h x 2).

    Every repeat of a case has the same companion, its first repeat's: the discretisation
    error belongs to the resolution, not to one realisation of a noisy march, whose noise
    both bars carry anyway. So k repeats run one set of companions, and a repeat whose own
    coarse realisation would diverge still gets its bar.

    Where the solver starts its companions from the run's fields
    (:meth:`~cavitybench.api.solver.Solver.companion_start`), each repeat has its own: it
    starts from that repeat's fields (``fields``, where the caller holds them, else the
    run's in ``store``), with the solver's companion options. Where neither has them (a run
    stored before every run kept its fields), the companion starts from rest."""
    return _companion(case, case.cls.companion_resolution(case.resolution), 0,
                      _run_fields(case, fields, store))


def _run_fields(case: Case, fields, store: ResultStore | None):
    """The fields a started companion of ``case`` starts from, or None: at hand, else stored
    (only where the solver starts its companions)."""
    if fields is None and case.cls.companion_start(case.scene) is not None:
        fields = _stored_fields(store, case.key)
    return fields


def _companion(case: Case, resolution: int, repeat: int, fields) -> Case:
    start = case.cls.companion_start(case.scene)
    if start is None or fields is None:
        return Case(case.solver_name, case.scene, resolution, case.options, repeat=repeat)
    return Case(case.solver_name, case.scene, resolution, {**case.options, **start},
                repeat=repeat, start=case.key, start_fields=fields)


def companion_cases(case: Case, fields=None, store: ResultStore | None = None) -> list[Case]:
    """The companions of ``case`` (:func:`companion_case`) in the order they are tried, each
    where the one before it failed; empty where the solver has no coarser resolution.

    After h x 2 comes h x 4/3, since a coarse companion may not converge where the run
    does. For a solver whose repeats are realisations
    (:attr:`~cavitybench.api.solver.Solver.realisations`), the h x 4/3 run is tried once more
    on the next realisation: a coarse march near its stability limit diverges in some
    realisations and converges in the others, and one that diverged says little about the
    grid. No resolution between h x 2 and h x 4/3 is tried: for Lagrangian ISPH at
    Ra = 1e6 such runs diverge in most realisations, and late, so they would cost more
    where they fail than the h x 4/3 run does."""
    n = case.cls.companion_resolution(case.resolution)
    if n is None:
        return []
    fields = _run_fields(case, fields, store)
    out = [companion_case(case, fields)]
    finer = max((3 * case.resolution + 1) // 4, n + 1)
    if case.cls.odd_companion and finer % 2 == 0:
        finer += 1
    if finer < case.resolution:
        out.append(_companion(case, finer, 0, fields))
    if case.cls.realisations:
        out.append(_companion(case, out[-1].resolution, 1, fields))
    return out


#: The smallest refinement ratio between the companion and the order check's run: below it,
#: where the solver's smallest resolution cuts h x 2 short (grid ISPH: 21 -> 11 -> 9 nodes,
#: a ratio of 1.22), the observed order is ill-determined. The fallback companion's h x 4/3
#: is the smallest ratio the estimate uses anywhere.
MIN_CHECK_RATIO = 4 / 3


def order_check_case(case: Case, companion: Case,
                     store: ResultStore | None = None) -> Case | None:
    """The companion's own companion, whose run lets three runs test the order that ``case``'s
    bar assumes (:attr:`~cavitybench.api.solver.Solver.checks_order`); None where the solver
    does not check, where the companion has no coarser resolution, or where that run would be
    less than :data:`MIN_CHECK_RATIO` coarser."""
    if not case.cls.checks_order or case.cls.convergence != "algebraic":
        return None
    n = case.cls.companion_resolution(companion.resolution)
    if n is None or companion.resolution < MIN_CHECK_RATIO * n:
        return None
    return companion_case(companion, store=store)


def add_estimate(case: Case, row: dict, store: ResultStore | None,
                 checkpoint_every: float | None = DEFAULT_INTERVAL_S,
                 time_budget: float | None = None, fields=None) -> dict:
    """The row with its discretisation errors from the companion run, run here (or reused
    from the store), or from the fallback companion where that failed, and the companion's
    companion that checks the order: :func:`attach_estimate`. ``fields``: the run's, which
    a started companion starts from (else it reads them from the store)."""
    tried, spent = [], []

    def run(c):
        out, _, was_stored = run_case(c, store, progress=Progress(time_budget=time_budget),
                                      checkpoint_every=checkpoint_every, estimate=None)
        spent.append(out.get("wall_s") or 0.0)
        return out, was_stored

    for companion in companion_cases(case, fields, store):
        coarse, reused = run(companion)
        tried.append(companion.resolution)
        if coarse["status"] == Status.CONVERGED:
            break
    coarsest = None
    check = (order_check_case(case, companion, store) if coarse["status"] == Status.CONVERGED
             else None)
    if check is not None:
        coarsest = run(check)[0]
    return attach_estimate(case, row, coarse, reused, tried, coarsest, sum(spent))


def attach_estimate(case: Case, row: dict, coarse: dict, reused: bool = False,
                    tried: list | None = None, coarsest: dict | None = None,
                    spent_s: float | None = None) -> dict:
    """The row with the discretisation errors of :mod:`cavitybench.analysis.estimate` against
    the companion's row ``coarse``: in ``uncertainty`` and ``uncertainty_kind`` (in quadrature
    with the solver's own), how they were made in ``discretisation``, the companions' wall
    time in ``estimate_s`` (``spent_s``: every companion run for it, failed ones too; the
    companion's alone by default). The companion is an ordinary run: stored, and reused by
    any study that needs it. ``tried``: the companion resolutions run, in order (``coarse``
    the last). ``coarsest``: the companion's companion, whose run checks the order where it
    converged."""
    row = dict(row)
    info = {"companion_key": coarse["key"], "companion_resolution": coarse["resolution"],
            "companion_status": coarse["status"], "companion_reused": bool(reused),
            "companion_repeat": int(coarse.get("repeat") or 0),
            "companions_tried": list(tried or [coarse["resolution"]]),
            "version": ESTIMATE_VERSION}
    if coarsest is not None:
        info["order_check_key"] = coarsest["key"]
        info["order_check_resolution"] = coarsest["resolution"]
        info["order_check_status"] = coarsest["status"]
        if coarsest["status"] != Status.CONVERGED:
            coarsest = None
    row["estimate_s"] = coarse["wall_s"] if spent_s is None else spent_s
    own, own_kind = own_uncertainty(row)
    if coarse["status"] != Status.CONVERGED:
        tried = info["companions_tried"]
        at = [f"{n}" if n not in tried[:i] else f"{n} on another realisation"
              for i, n in enumerate(tried)]
        why = f"none: no companion run converged (at {', '.join(at)})"
        row["discretisation"] = {**info, "status": why, "own": own, "own_kind": own_kind}
        # a bar without its discretisation part says so: it covers the noise alone
        row["uncertainty"] = {**dict.fromkeys(row.get("uncertainty") or {}), **own}
        row["uncertainty_kind"] = {k: f"{v} ({why}: no discretisation part)"
                                   for k, v in own_kind.items()}
        return row
    disc, disc_kind, orders = discretisation_errors(case.cls, row, coarse, coarsest)
    row["uncertainty"], row["uncertainty_kind"] = combine(own, own_kind, disc, disc_kind)
    row["discretisation"] = {**info, "status": "estimated", "u": disc, "orders": orders,
                             "own": own, "own_kind": own_kind}
    rates = growth_rates(case.cls, row, coarse)
    if rates is not None:
        row["discretisation"]["growth_rates"] = rates
    return row


def row_to_json(row: dict, store_root=None) -> dict:
    """The ``run --json`` object of a (decoded) row: solver, resolution, h_eff, scene,
    status, metrics, timing, and the eigenvalues and the limit cycle where the scene asks
    for them (None otherwise)."""
    return {
        "solver": row["solver"],
        "resolution": row["resolution"],
        "h_eff": row["h_eff"],
        "scene": {"name": row["scene_name"], **row["scene"]},
        "options": row["options"],
        "status": row["status"],
        "reason": row["reason"],
        "steps": row["steps"],
        "residual": row["residual"],
        "residual_kind": row["residual_kind"],
        "metrics": {k: plain(row.get(k)) for k in metric_names()},
        "uncertainty": {k: (row.get("uncertainty") or {}).get(k) for k in metric_names()},
        "uncertainty_kind": {k: (row.get("uncertainty_kind") or {}).get(k)
                             for k in metric_names()},
        "timing": {"setup_s": row["setup_s"], "warmup_s": row["warmup_s"],
                   "solve_s": row["solve_s"], "cpu_s": row.get("cpu_s"),
                   "process_cpu_s": row.get("process_cpu_s"),
                   "estimate_s": row.get("estimate_s")},
        "peak_memory_mb": plain(row["peak_memory_mb"]),
        "eigenvalues": (row.get("run_extra") or {}).get("eigenvalues"),
        "cycle": _cycle_json(row),
        "verdict": _verdicts(row, store_root),
        "resolution_verdict": (resolution_verdict(row)[0]
                               if row["status"] == Status.CONVERGED else None),
        "stability": stability_json(row, literature_onset(row["scene"])),
        "discretisation": row.get("discretisation"),
        "key": row["key"],
    }


def _cycle_json(row: dict) -> dict | None:
    """The limit cycle of a transient run that asked for it: its status, frequency,
    amplitude, mean Nu, where it settled and over how many cycles, with the uncertainties
    (None for any other run)."""
    if "cycle_status" not in row:
        return None
    u = row.get("uncertainty") or {}
    return {"status": row["cycle_status"], "frequency": row.get("cycle_frequency"),
            "frequency_u": u.get("cycle_frequency"), "amplitude": row.get("cycle_amplitude"),
            "amplitude_u": u.get("cycle_amplitude"),
            "nu_hot_mean": row.get("nu_hot_mean") if row.get("cycle_frequency") else None,
            "nu_hot_mean_u": u.get("nu_hot_mean") if row.get("cycle_frequency") else None,
            "settled_at": row.get("cycle_settled_at"), "cycles": row.get("cycle_cycles")}


def literature_onset(scene_dict: dict) -> tuple | None:
    """(Ra_c, source) of the literature's onset of unsteadiness for the scene, or None."""
    anchor = onset_anchor(scene_dict)
    return None if anchor is None else (anchor.value, anchor.source)


def stability_json(row: dict, onset: tuple | None) -> dict | None:
    """``{"verdict", "evidence"}`` of a converged steady run
    (:func:`cavitybench.analysis.stability.physical_verdict`), else None."""
    found = physical_verdict(row, onset)
    return None if found is None else {"verdict": found[0], "evidence": found[1]}


def _verdicts(row: dict, store_root=None) -> dict:
    """metric -> {error, flag, covered} against the scene's reference
    (:func:`cavitybench.analysis.reference.reference_for`: the literature where it covers the scene,
    else the in-house reference stored in ``store_root``; :func:`cavitybench.analysis.uncertainty.
    verdict`)."""
    out = {}
    for m in metric_names():
        ref = reference_for(row["scene"], m, store_root)
        if ref is None or row.get(m) is None:
            continue
        v = verdict(row[m], run_uncertainty(row, m)[0], ref)
        out[m] = {"error": v.error, "flag": v.flag, "covered": v.covered,
                  "reference": ref.source}
    return out
