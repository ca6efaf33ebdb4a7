"""The conformance check: what every solver, ours or a third party's, must satisfy.

Call :func:`check_solver` from a plugin's own tests::

    from cavitybench.harness.conformance import check_solver
    def test_conformance():
        check_solver("mysolver")

It checks, in order: the interface shape (declared metadata of the right types, consistent
resolutions, options whose defaults pass their own validation); a tiny smoke run at Ra = 1e3;
bitwise determinism of two identical runs, on the solver's declared ``determinism_case`` (long
enough to reach every adaptive path) where it has one, and across two thread counts where it
declares ``thread_invariant``; a second repeat that is another realisation exactly where the
solver declares ``realisations``;
metric sanity (pure conduction, Ra = 0, gives Nu = 1 on both walls, to the solver's declared
``conduction_tol``); performance knobs (options of role ``performance``) that leave the answer
within their declared ``invariance_tol`` (devito's rule); refusal of bad options and of a
resolution below the minimum. Each failure raises AssertionError saying what is wrong.

A chaotic march turns a knob's round-off differences into another realisation, so on such a
case a knob is held to the noise of the answer, not to a tolerance:
:func:`check_knobs_against_noise` (a minute for Lagrangian ISPH; the slow tier runs it).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

from cavitybench.api.metrics import compute_metrics
from cavitybench.api.scene import Scene
from cavitybench.api.solver import (PERFORMANCE, TIME_STEP, Capabilities, Progress, Solution,
                                    Solver, Status)
from cavitybench.base.errors import InputError
from cavitybench.harness.runner import seed_global_generators
from cavitybench.plugins import registry

#: The metrics a performance knob must leave unchanged.
INVARIANT_METRICS = ("nu_hot_mean", "nu_cold_mean", "u_max", "v_max")


def _resolve(solver) -> type[Solver]:
    if isinstance(solver, str):
        return registry.get_solver_class(solver)
    if isinstance(solver, type) and issubclass(solver, Solver):
        return solver
    raise TypeError(f"{solver!r} is neither a registry name nor a Solver subclass")


def check_interface(cls: type[Solver]) -> None:
    """The declarations a solver class must make, each of the right type and consistent."""
    for attr, kind in (("name", str), ("description", str), ("version", str),
                       ("resolution_meaning", str), ("default_resolution", int),
                       ("min_resolution", int)):
        value = getattr(cls, attr, None)
        assert isinstance(value, kind) and value != "", f"{cls.__name__}.{attr} must be a {kind.__name__}"
    assert isinstance(cls.capabilities, Capabilities), "capabilities must be a Capabilities"
    assert set(cls.capabilities.modes) <= {"steady", "transient"} and cls.capabilities.modes
    assert cls.min_resolution <= cls.default_resolution, "min_resolution > default_resolution"
    ladder = tuple(cls.refinement_ladder)
    assert len(ladder) >= 3, "refinement_ladder needs at least three resolutions"
    assert list(ladder) == sorted(ladder) and ladder[0] >= cls.min_resolution, \
        "refinement_ladder must increase from at least min_resolution"
    assert isinstance(cls.conduction_tol, float) and cls.conduction_tol > 0
    check_option_declarations(cls)
    check_companion_start(cls)


def check_option_declarations(cls: type[Solver]) -> None:
    """Option names are unique, every default and probe passes its own check, and at most
    one option sets the time step."""
    names = [o.name for o in cls.options]
    assert len(names) == len(set(names)), "duplicate option names"
    for spec in cls.options:
        assert spec.parse(spec.default) == spec.default, f"default of {spec.name} fails its check"
        if spec.role == PERFORMANCE:
            for value in spec.probe_values():
                spec.parse(value)  # a probe must be an allowed value
    assert cls.resolve_options({}) == {o.name: o.default for o in cls.options}
    assert len(cls.options_with_role(TIME_STEP)) <= 1, "at most one time-step option"


#: Scenes on which a solver's started companions are checked (:func:`check_companion_start`):
#: Ra from conduction to past the onset, at three Prandtl numbers.
START_SCENES = tuple(Scene(ra=ra, pr=pr) for ra in (0.0, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8)
                     for pr in (0.01, 0.71, 7.0))


def check_companion_start(cls: type[Solver]) -> None:
    """Where a solver starts its companions from the run's fields
    (:meth:`~cavitybench.api.solver.Solver.companion_start`), their option values are its
    own options' allowed values, and none of them is a knob the answer depends on beyond the
    resolution (the time step, one that moves the answer): the companion must differ from
    the run in its resolution alone, or its difference is no discretisation error."""
    specs = cls.option_specs()
    for scene in START_SCENES:
        given = cls.companion_start(scene)
        if given is None:
            continue
        assert isinstance(given, dict), "companion_start must return a dict or None"
        try:
            cls.resolve_options(given)
        except InputError as exc:
            raise AssertionError(f"companion_start at Ra = {scene.ra:g}, Pr = {scene.pr:g}: "
                                 f"{exc}") from None
        for name in given:
            spec = specs[name]
            assert spec.role != TIME_STEP and not spec.moves_answer, \
                f"companion_start changes {name}, which the answer depends on"


#: The seed of the conformance runs (the harness seeds every run from its key).
SEED = 20131015


def _run(cls, scene, resolution, options: dict | None = None, repeat: int = 0) -> Solution:
    seed_global_generators(SEED)
    sol = cls().solve(scene, resolution, cls.resolve_options(options),
                      Progress(seed=SEED, repeat=repeat))
    assert isinstance(sol, Solution), "solve() must return a Solution"
    return sol


def _fingerprint(sol: Solution) -> dict:
    """What two identical runs must share bitwise: steps, status, wall means, fields."""
    out = {"status": sol.run.status, "steps": sol.run.steps, "t_final": sol.run.t_final,
           "nu_hot_mean": sol.nu_hot_mean, "nu_cold_mean": sol.nu_cold_mean}
    if sol.fields is not None:
        out.update({name: sol.fields.points(name)[2].tobytes() for name in sol.fields.names})
    return out


def check_determinism(cls, scene: Scene, resolution: int, first: Solution) -> None:
    """Two identical runs are bitwise equal: the smoke run repeated, and the solver's declared
    ``determinism_case`` (a long case through every adaptive path), twice in this process
    and, for a ``thread_invariant`` solver registered by name, once more in a child process
    with another thread count."""
    a, b = _fingerprint(first), _fingerprint(_run(cls, scene, resolution))
    for key in a:
        assert a[key] == b[key], f"two identical runs differ in {key}"
    if cls.determinism_case is None:
        return
    ra, n = cls.determinism_case
    long = scene.with_(ra=ra, name="conformance-determinism")
    first_long = _run(cls, long, n)
    a = _fingerprint(first_long)
    b = _fingerprint(_run(cls, long, n))
    for key in a:
        assert a[key] == b[key], f"two identical runs of Ra = {ra:g} at {n} differ in {key}"
    if cls.thread_invariant and cls.name in registry._entry_points() \
            and registry.get_solver_class(cls.name) is cls:  # a child process can load it
        other = _run_in_child(cls.name, long, n, threads=2)
        mine = {"steps": first_long.run.steps, "nu_hot_mean": first_long.nu_hot_mean}
        assert other == mine, f"one thread and two threads differ: {mine} against {other}"


def check_realisations(cls, scene: Scene, resolution: int, first: Solution) -> None:
    """A second repeat is another realisation where the solver declares ``realisations``, and
    the first one again where it does not: tradeoff averages repeats only where they differ,
    and the estimate retries a diverged companion on the next realisation only where there
    is one."""
    a, b = _fingerprint(first), _fingerprint(_run(cls, scene, resolution, repeat=1))
    same = all(a[key] == b[key] for key in a)
    if cls.realisations:
        assert not same, ("the solver declares realisations, but its second repeat is "
                          "bitwise the first")
    else:
        differ = [key for key in a if a[key] != b[key]]
        assert same, (f"a second repeat differs from the first in {differ}: a solver whose "
                      "repeats are realisations declares realisations = True")


def _run_in_child(name: str, scene: Scene, resolution: int, threads: int) -> dict:
    code = ("import json, sys; from cavitybench import registry; "
            "from cavitybench.harness.conformance import _run; from cavitybench.api.scene import Scene; "
            "d = json.loads(sys.argv[1]); cls = registry.get_solver_class(d['name']); "
            "s = _run(cls, Scene.from_dict(d['scene']), d['n']); "
            "print(json.dumps({'steps': s.run.steps, 'nu_hot_mean': s.nu_hot_mean}))")
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), OPENBLAS_NUM_THREADS=str(threads),
               MKL_NUM_THREADS=str(threads), NUMBA_NUM_THREADS=str(threads))
    data = {k: v for k, v in scene.to_dict().items() if k != "name"}
    arg = json.dumps({"name": name, "scene": data, "n": resolution})
    out = subprocess.run([sys.executable, "-c", code, arg], capture_output=True, text=True,
                         env=env)
    assert out.returncode == 0, f"the run with {threads} threads failed: {out.stderr[-500:]}"
    return json.loads(out.stdout.strip().splitlines()[-1])


def check_performance_knobs(cls, scene: Scene, resolution: int, baseline: dict) -> None:
    """Every performance knob at each of its probe values gives the default run's metrics
    to the knob's ``invariance_tol`` (relative)."""
    for spec in cls.options_with_role(PERFORMANCE):
        for value in spec.probe_values():
            sol = _run(cls, scene, resolution, {spec.name: value})
            assert sol.status == Status.CONVERGED, \
                f"{spec.name}={value!r}: {sol.status} ({sol.run.reason})"
            metrics = compute_metrics(sol, scene.aspect)
            for key in INVARIANT_METRICS:
                a, b = baseline.get(key), metrics.get(key)
                if a is None and b is None:
                    continue
                change = abs(b - a) / max(abs(a), 1e-300)
                assert change <= spec.invariance_tol, (
                    f"performance knob {spec.name}={value!r} moves {key} by {change:.2e} "
                    f"(declared invariance_tol {spec.invariance_tol:g})")


#: The family-wise false-alarm rate of :func:`check_knobs_against_noise`: the chance that a
#: knob which leaves the statistics alone fails on one of its comparisons.
KNOB_ALPHA = 0.01


def noise_limit(u_a: float, u_b: float, dof: int, comparisons: int) -> float:
    """The largest |a - b| two noisy estimates of one value may differ by: the two-sided
    Student-t quantile at ``KNOB_ALPHA / comparisons`` (Bonferroni over the comparisons made)
    times the standard error of the difference. Each expanded uncertainty is t_0.975(dof)
    standard errors (:func:`cavitybench.numerics.steady.coverage_factor`)."""
    from scipy.stats import t  # SciPy loads on first use (start-up: tests/test_startup.py)

    k95 = float(t.ppf(0.975, dof))
    return float(t.ppf(1 - KNOB_ALPHA / (2 * comparisons), dof)) * math.hypot(u_a, u_b) / k95


def check_knobs_against_noise(cls, scene: Scene | None = None,
                              resolution: int | None = None) -> list[dict]:
    """Every performance knob moves no metric by more than the metric's noise allows
    (:func:`noise_limit`), on the solver's ``determinism_case``, where a chaotic march
    amplifies the knob's round-off differences into another realisation. A solver whose
    runs carry no noise uncertainty (``Solution.uncertainty_dof``) is checked exactly by
    :func:`check_performance_knobs` instead. Returns the comparisons made, for a report."""
    if scene is None:
        if cls.determinism_case is None:
            return []
        ra, resolution = cls.determinism_case
        scene = Scene(ra=ra, name="conformance-noise")
    base = _run(cls, scene, resolution)
    if not base.uncertainty_dof:
        return []
    probes = [(spec.name, v) for spec in cls.options_with_role(PERFORMANCE)
              for v in spec.probe_values()]
    metrics = [m for m in INVARIANT_METRICS if m in base.uncertainty_dof]
    count = max(1, len(probes) * len(metrics))
    a = compute_metrics(base, scene.aspect)
    out = []
    for name, value in probes:
        sol = _run(cls, scene, resolution, {name: value})
        assert sol.status == Status.CONVERGED, f"{name}={value!r}: {sol.status}"
        b = compute_metrics(sol, scene.aspect)
        for m in metrics:
            dof = min(base.uncertainty_dof[m], sol.uncertainty_dof.get(m, 1))
            limit = noise_limit(base.uncertainty[m], sol.uncertainty[m], dof, count)
            out.append({"knob": name, "value": value, "metric": m, "change": b[m] - a[m],
                        "limit": limit})
            assert abs(b[m] - a[m]) <= limit, (
                f"performance knob {name}={value!r} moves {m} by {b[m] - a[m]:.3g}, beyond "
                f"its noise ({limit:.3g}: family-wise {KNOB_ALPHA:g} over {count} "
                "comparisons); it changes the answer, so it is no performance knob: drop its "
                "role (every option is in the run key) and say what it moves")
    return out


def check_solver(solver, resolution: int | None = None,
                 conduction_tol: float | None = None) -> dict:
    """Run the whole conformance check; returns the smoke run's metrics.

    Parameters
    ----------
    solver : str or Solver subclass
    resolution : int, optional
        Tiny resolution for the runs (default: the solver's ``smoke_resolution`` or minimum).
    conduction_tol : float, optional
        Allowed |Nu - 1| for pure conduction (default: the solver's ``conduction_tol``).
    """
    cls = _resolve(solver)
    check_interface(cls)
    conduction_tol = cls.conduction_tol if conduction_tol is None else conduction_tol
    n = resolution or cls.smoke_resolution or cls.min_resolution
    mode = "steady" if "steady" in cls.capabilities.modes else "transient"
    scene = Scene(ra=1e3, mode=mode, t_end=0.5, history_interval=0.05, name="conformance")
    first, metrics = check_smoke_run(cls, scene, n)
    check_determinism(cls, scene, n, first)
    check_realisations(cls, scene, n, first)
    check_performance_knobs(cls, scene, n, metrics)
    check_conduction(cls, scene, n, conduction_tol)
    check_refusals(cls)
    return metrics


def check_smoke_run(cls, scene, n: int):
    """The run at Ra = 1e3 converges and its wall Nu are plausible; (solution, metrics)."""
    first = _run(cls, scene, n)
    assert first.status == Status.CONVERGED, f"smoke run: {first.status} ({first.run.reason})"
    assert isinstance(first.unknowns, int) and first.unknowns > 0, \
        "Solution.unknowns (per scalar field) must be a positive int"
    metrics = compute_metrics(first)
    for key in ("nu_hot_mean", "nu_cold_mean"):
        assert metrics[key] is not None and math.isfinite(metrics[key]), f"{key} missing"
    # sanity, not accuracy: Nu(Ra = 1e3) is 1.118; a sign or scaling slip lands far outside
    assert 0.9 <= metrics["nu_hot_mean"] <= 1.5, f"Ra = 1e3 Nu {metrics['nu_hot_mean']} implausible"
    return first, metrics


def check_conduction(cls, scene, n: int, conduction_tol: float) -> None:
    """At Ra = 0 heat crosses by conduction alone: Nu = 1 on both walls."""
    cond = _run(cls, scene.with_(ra=0.0), n)
    assert cond.status == Status.CONVERGED, f"conduction run: {cond.status}"
    for key in ("nu_hot_mean", "nu_cold_mean"):
        value = getattr(cond, key)
        assert abs(value - 1.0) <= conduction_tol, f"conduction {key} = {value!r}, not 1"


def _bad_values(spec) -> list:
    """Values ``spec`` must refuse: outside its choices, below its minimum, not a number."""
    bad = []
    if spec.choices is not None:
        bad.append("__not_a_choice__")
    if spec.minimum is not None:
        bad.append(spec.minimum - 1 if spec.kind is int else spec.minimum * 0.5 - 1)
    if spec.kind in (int, float):
        bad.append("abc")
    return bad


def _refused(call) -> bool:
    try:
        call()
    except InputError:
        return True
    return False


def check_refusals(cls) -> None:
    """An unknown option, a bad option value and a resolution below the minimum are
    refused with an InputError."""
    if not _refused(lambda: cls.resolve_options({"no_such_option__": 1})):
        raise AssertionError("an unknown option was accepted")
    for spec in cls.options:
        for value in _bad_values(spec):
            if not _refused(lambda s=spec, v=value: cls.resolve_options({s.name: v})):
                raise AssertionError(f"option {spec.name} accepted the bad value {value!r}")
    if not _refused(lambda: cls.check_resolution(cls.min_resolution - 1)):
        raise AssertionError("a resolution below the minimum was accepted")
