"""The conformance kit over the whole registry: every registered solver, ours or a plugin's,
passes the same checks with the tolerances it declares (Dedalus's rule: every registered
scheme tested automatically)."""

import numpy as np
import pytest

from cavitybench.api.fields import TensorGridFields, trapezoid_weights
from cavitybench.api.solver import (PERFORMANCE, TIME_STEP, Capabilities, History, OptionSpec,
                                    RunInfo, Solution, Solver, Status)
from cavitybench.harness.conformance import check_solver
from cavitybench.plugins import registry


@pytest.mark.parametrize("name", registry.available_solvers())
def test_every_registered_solver_conforms(name):
    check_solver(name)


class _CourantHeat(Solver):
    """A third party's marching solver: explicit heat equation (the fluid at rest), whose
    time-step option has a name of its own (``courant``) and a performance knob (``chunk``)."""

    name = "courant-heat"
    description = "test plugin: explicit conduction march"
    capabilities = Capabilities()
    resolution_meaning = "nodes per side"
    default_resolution = 9
    min_resolution = 5
    refinement_ladder = (5, 9, 17)
    smoke_resolution = 5
    conduction_tol = 1e-10
    options = (OptionSpec("courant", 0.2, "dt h^-2", minimum=0.01, maximum=0.25,
                          role=TIME_STEP, refine_factor=0.5),
               OptionSpec("chunk", 1, "steps per vectorised block", minimum=1,
                          role=PERFORMANCE, invariance_tol=0.0, probe=(3,)))

    def solve(self, scene, resolution, options, progress):
        x = np.linspace(0, 1, resolution)
        y = np.linspace(0, scene.aspect, resolution)
        h = x[1]
        dt = options["courant"] * h * h
        T = 1 - np.meshgrid(x, y, indexing="ij")[0] + 0.1 * np.outer(np.sin(np.pi * x),
                                                                     np.sin(np.pi * y / scene.aspect))
        t_end = scene.t_end if scene.mode == "transient" else 2.0  # steady: decayed
        t, hist_t, hist_nu = 0.0, [], []
        wy = trapezoid_weights(y)
        while t < t_end - 1e-12:
            for _ in range(options["chunk"]):  # a performance knob: the same steps
                T[1:-1, 1:-1] += dt / h**2 * (T[2:, 1:-1] + T[:-2, 1:-1] + T[1:-1, 2:]
                                              + T[1:-1, :-2] - 4 * T[1:-1, 1:-1])
                t += dt
                hist_t.append(t)
                hist_nu.append(float(wy @ ((T[0] - T[1]) / h)) / scene.aspect)
                if t >= t_end - 1e-12:
                    break
        nu = (T[0] - T[1]) / h
        zero = np.zeros_like(T)
        fields = TensorGridFields(x, y, {"u": zero, "v": zero, "T": T, "psi": zero,
                                         "qx": zero})
        hist = np.asarray(hist_nu)
        history = History(np.asarray(hist_t), hist, hist, np.zeros_like(hist),
                          np.zeros_like(hist))
        mean = float(wy @ nu) / scene.aspect
        return Solution(self.name, resolution, T.size, RunInfo(Status.CONVERGED, "t_end"),
                        nu_hot_mean=mean, nu_cold_mean=mean, wall_nu={"hot": (y, nu)},
                        fields=fields, history=history)


@pytest.fixture
def courant_heat():
    registry.register_solver(_CourantHeat)
    yield _CourantHeat
    registry.unregister_solver(_CourantHeat.name)


def test_a_plugin_time_step_of_its_own_name_gets_the_refined_run(courant_heat, tmp_path):
    """Neither the transient study nor the stability study names the option: they find it by
    its role, and the conformance kit checks its performance knob."""
    from cavitybench.studies.base import Runner
    from cavitybench.studies.stability import StabilityStudy
    from cavitybench.studies.transient import TransientStudy

    check_solver(courant_heat.name)  # includes the knob-invariance check of `chunk`
    study = TransientStudy([courant_heat.name], ra=0.0, t_end=0.05, history_interval=0.01,
                           snapshots=[0.05])
    refined = [c for c in study.cases() if c.options["courant"] != 0.2]
    assert [c.options["courant"] for c in refined] == [0.1]
    record = study.run(Runner(str(tmp_path / "results")))
    assert sum(v["role"] == "refined" for v in record.params["roles"].values()) == 1
    cells = StabilityStudy([courant_heat.name], "time_step", "resolution", ras=[0.0],
                           resolutions=[5], time_steps=[0.5, 1, 1.25]).cases()
    assert [c.options["courant"] for c in cells] == pytest.approx([0.1, 0.2, 0.25])


def test_a_knob_that_moves_the_answer_fails_the_check(courant_heat):
    """Break the knob once: a `chunk` that changes the step count must be caught."""
    class Broken(courant_heat):
        name = "courant-broken"

        def solve(self, scene, resolution, options, progress):
            options = dict(options, courant=options["courant"] / options["chunk"])
            return super().solve(scene, resolution, options, progress)

    with pytest.raises(AssertionError, match="performance knob chunk"):
        check_solver(Broken)


def test_a_solver_is_held_to_what_it_declares_of_its_repeats(courant_heat):
    """Issue 30: a second repeat is another realisation exactly where the solver declares
    ``realisations`` (tradeoff averages such repeats; the estimate retries a companion on
    them). Broken both ways: a jitter undeclared, and a declaration without one."""
    class Jittered(courant_heat):
        name = "courant-jittered"

        def solve(self, scene, resolution, options, progress):
            sol = super().solve(scene, resolution, options, progress)
            sol.nu_hot_mean += 1e-12 * progress.repeat
            return sol

    with pytest.raises(AssertionError, match="a second repeat differs from the first"):
        check_solver(Jittered)
    Jittered.realisations = True
    check_solver(Jittered)

    class Claims(courant_heat):
        name = "courant-claims"
        realisations = True

    with pytest.raises(AssertionError, match="second repeat is bitwise the first"):
        check_solver(Claims)


def test_a_started_companion_may_change_only_what_leaves_the_discretisation(courant_heat):
    """A companion started from the run's fields must differ from it in its resolution alone:
    its options are the solver's own, and it leaves the time step and every knob the answer
    depends on as they are (the difference would be no discretisation error)."""
    class Started(courant_heat):
        name = "courant-started"
        options = courant_heat.options + (OptionSpec("relax", 1.0, "an answer's knob",
                                                     minimum=0.1, moves_answer=True),)

        @classmethod
        def companion_start(cls, scene):
            return {"chunk": 2} if scene.ra >= 1e6 else None

    check_solver(Started)
    for given, match in (({"chunks": 2}, "companion_start at Ra = 1e.06, Pr = 0.01: .*'chunks'"),
                         ({"chunk": 0}, "companion_start at Ra = 1e.06, Pr = 0.01: .*chunk"),
                         ({"courant": 0.1}, "changes courant, which the answer depends on"),
                         ({"relax": 0.5}, "changes relax, which the answer depends on")):
        Started.companion_start = classmethod(
            lambda cls, scene, g=given: g if scene.ra >= 1e6 else None)
        with pytest.raises(AssertionError, match=match):
            check_solver(Started)


class _NoisyMarch(Solver):
    """A noisy march whose performance knob ``blocks`` shifts Nu by :attr:`shift`, and whose
    runs carry a batch-means uncertainty of 0.01 with 3 degrees of freedom."""

    name = "noisy-march"
    description = "test plugin: a time average with noise"
    capabilities = Capabilities(modes=("steady",))
    resolution_meaning = "nodes per side"
    default_resolution = 9
    min_resolution = 5
    refinement_ladder = (5, 9, 17)
    determinism_case = (1e5, 9)
    options = (OptionSpec("blocks", 1, "steps per block", minimum=1, role=PERFORMANCE,
                          invariance_tol=0.0, probe=(2,)),)
    shift = 0.0

    def solve(self, scene, resolution, options, progress):
        nu = 2.0 + self.shift * (options["blocks"] - 1)
        return Solution(self.name, resolution, resolution ** 2,
                        RunInfo(Status.CONVERGED, "steady"), nu_hot_mean=nu, nu_cold_mean=nu,
                        uncertainty={"nu_hot_mean": 0.01, "nu_cold_mean": 0.01},
                        uncertainty_dof={"nu_hot_mean": 3, "nu_cold_mean": 3})


def test_a_performance_knob_may_move_a_noisy_answer_only_within_its_noise():
    """Issue 30 (devito's rule for a chaotic march): LU against AMG moves Lagrangian ISPH's
    Nu by 0.5 % at Ra = 1e5, a new realisation within the batch-means noise. The limit is the
    Student-t quantile at 1 % family-wise (Bonferroni) times the standard error of the
    difference: 2 comparisons, 3 degrees of freedom, t = 7.45 against t_0.975 = 3.18."""
    from scipy.stats import t

    from cavitybench.harness.conformance import KNOB_ALPHA, check_knobs_against_noise, noise_limit

    limit = t.ppf(1 - KNOB_ALPHA / 4, 3) * np.hypot(0.01, 0.01) / t.ppf(0.975, 3)
    assert noise_limit(0.01, 0.01, 3, 2) == pytest.approx(limit)
    assert 0.0330 < limit < 0.0332
    _NoisyMarch.shift = 0.03
    found = check_knobs_against_noise(_NoisyMarch)
    assert [c["metric"] for c in found] == ["nu_hot_mean", "nu_cold_mean"]
    _NoisyMarch.shift = 0.034
    with pytest.raises(AssertionError, match="blocks=2 moves nu_hot_mean by 0.034, beyond"):
        check_knobs_against_noise(_NoisyMarch)


@pytest.mark.slow
def test_every_performance_knob_stays_within_the_noise_of_a_chaotic_march():
    """Lagrangian ISPH at Ra = 1e5 on 20^2 (its determinism case), every probe of
    ppe_preconditioner, amg_reuse and lu_reuse (measured: at most 0.23 of the limit,
    jacobi's nu_cold_mean, 23 December 2026; about 60 s)."""
    from cavitybench.harness.conformance import check_knobs_against_noise

    for name in registry.available_solvers():
        check_knobs_against_noise(registry.get_solver_class(name))
