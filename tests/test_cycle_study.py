"""The cycle study (issue 33): transient solvers judged on a limit cycle against a reference,
with the cheapest run within 1 % in frequency and, where a solver finds no cycle, what it did
instead; on oscillators whose errors are known."""

import math

import numpy as np
import pytest
from signal_solvers import SignalSolver

from cavitybench.api import TIME_STEP, OptionSpec
from cavitybench.base.errors import InputError
from cavitybench.harness.store import ResultStore
from cavitybench.plugins import registry
from cavitybench.studies.base import Runner, run_study
from cavitybench.studies.cycle import CycleStudy, misbehaviour, reference_values

OMEGA, AMPLITUDE, MEAN = 2000.0, 0.3, 8.0


class _Reference(SignalSolver):
    """A saturated oscillation Nu = MEAN + A cos(omega t), exact whatever its options."""

    name = "cycle-reference"
    description = "test plugin: an exact limit cycle"
    resolution_meaning = "any"
    options = (OptionSpec("dt_factor", 1.0, "time-step factor", minimum=1e-3, maximum=10.0,
                          role=TIME_STEP, refine_factor=0.5),)

    def rates(self, resolution, dt_factor):
        """(frequency, amplitude decay rate, phase noise) of the discrete cycle."""
        return OMEGA, 0.0, 0.0

    def step(self, scene, resolution, options):
        return 2 * math.pi / OMEGA / 64

    def signal(self, scene, resolution, options, dt):
        omega, decay, noise = self.rates(resolution, options["dt_factor"])
        rng = np.random.default_rng(resolution)
        phase, amp = 0.0, AMPLITUDE
        while True:
            phase += omega * dt + noise * rng.standard_normal()
            amp *= math.exp(-decay * dt)
            yield MEAN + amp * math.cos(phase)


class _Judged(_Reference):
    """A phase error of 3 % x dt_factor at resolution 10; at 11 a numerical damping that
    kills the cycle at every step, at 13 above dt_factor 0.5 only; at 12 a phase noise that
    never lets it settle."""

    name = "cycle-judged"

    def rates(self, resolution, dt_factor):
        damped = resolution == 11 or (resolution == 13 and dt_factor > 0.5)
        return (OMEGA * (1 + 0.03 * dt_factor), 400.0 if damped else 0.0,
                0.05 if resolution == 12 else 0.0)


@pytest.fixture
def plugins():
    for cls in (_Reference, _Judged):
        registry.register_solver(cls)
    yield
    for cls in (_Reference, _Judged):
        registry.unregister_solver(cls.name)


def test_each_run_is_judged_against_the_reference(tmp_path, plugins):
    study = CycleStudy(["cycle-judged"], ra=2.15e6,
                       resolutions={"cycle-judged": [10, 11, 12, 13]},
                       time_steps={"cycle-judged": [1.0, 0.5, 0.25]}, t_end=0.1,
                       history_interval=2 * math.pi / OMEGA / 64, cycle_tol=1e-5,
                       reference="cycle-reference", reference_resolutions=[10, 20],
                       reference_steps=[1.0, 0.5])
    record, report = run_study(study, Runner(str(tmp_path)))
    rows = ResultStore(tmp_path).records(record.keys)
    ref = reference_values([r for r in rows if r["solver"] == "cycle-reference"])
    assert ref["cycle_frequency"][0] == pytest.approx(OMEGA, rel=1e-6)
    assert ref["cycle_amplitude"][0] == pytest.approx(AMPLITUDE, rel=1e-4)
    table = next(t for t in report.tables if t.title == "Limit cycle per run")
    by = {(r[0], r[1], r[2]): r for r in table.rows}
    for dt, err in ((1.0, 3.0), (0.5, 1.5), (0.25, 0.75)):
        shown = by[("cycle-judged", "10", f"dt_factor {dt:g}")][7]
        assert float(shown.rstrip(" %")) == pytest.approx(err, rel=1e-3), shown
    assert "own onset" in by[("cycle-judged", "11", "dt_factor 0.25")][-1]  # every step
    assert "time step's numerical damping" in by[("cycle-judged", "13", "dt_factor 1")][-1]
    assert "approaching" in misbehaviour({"status": "not_periodic",
                                          "cycle_status": "approaching"})
    assert by[("cycle-judged", "13", "dt_factor 0.5")][-1] == ""
    assert "never settles" in by[("cycle-judged", "12", "dt_factor 1")][-1]
    cost = {r[0]: r for r in next(t for t in report.tables
                                   if t.title.startswith("Cost to 1 %")).rows}
    assert cost["cycle-judged"][1] == "10, dt_factor 0.25"  # the only run within 1 %
    # the reference's runs but its finest are judged too (both exact here)
    assert cost["cycle-reference"][1] in ("10, dt_factor 1", "10, dt_factor 0.5")
    assert report.figures


def test_the_reference_bar_is_its_last_steps_in_time_and_resolution(plugins):
    def row(n, dt, omega, amp, u=None):
        return {"solver": "cycle-reference", "resolution": n, "options": {"dt_factor": dt},
                "cycle_frequency": omega, "cycle_amplitude": amp, "nu_hot_mean": 8.0,
                "uncertainty": {} if u is None else {"cycle_frequency": u}}

    rows = [row(40, 1.0, 2000.0, 0.30), row(40, 0.5, 2000.5, 0.31), row(40, 0.25, 2000.6, 0.312),
            row(48, 0.25, 2000.4, 0.32), row(56, 0.25, 2000.45, 0.321, u=0.03)]
    ref = reference_values(rows)
    # value: 56 at the smallest step. Bar: the time step's GCI from the three steps at 40
    # (differences 0.5 then 0.1: order log2 5, so 1.25 x 0.1 / (2^p - 1) = 0.03125), the
    # last refinement in degree (48 -> 56) and the run's own spread
    assert ref["cycle_frequency"] == pytest.approx((2000.45, math.hypot(0.03125, 0.05, 0.03)))
    assert ref["cycle_amplitude"] == pytest.approx((0.321, math.hypot(0.000625, 0.001)))
    # two steps: the change between them
    two = reference_values(rows[1:])
    assert two["cycle_frequency"] == pytest.approx((2000.45, math.hypot(0.1, 0.05, 0.03)))
    rows[1]["cycle_frequency"] = None
    assert reference_values(rows)["cycle_frequency"] is None


def test_what_went_wrong_is_named():
    assert misbehaviour({"status": "converged", "cycle_frequency": 1.0}) == ""
    assert misbehaviour({"status": "diverged"}) == "diverged"
    for decayed in ("steady", "decaying"):
        assert "damping" in misbehaviour({"status": "not_periodic", "cycle_status": decayed,
                                          "solver": "fem", "options": {"dt": 1e-4}})
    assert "never settles" in misbehaviour({"status": "not_periodic",
                                            "cycle_status": "irregular"})


def test_bad_cycle_input_is_refused_before_any_run():
    with pytest.raises(InputError, match="--solvers"):
        CycleStudy(["no-such-solver"])
    with pytest.raises(InputError, match="--reference-steps"):
        CycleStudy(reference_steps=[0.1, 0.15])
    with pytest.raises(InputError, match="--reference-resolutions"):
        CycleStudy(reference_resolutions=[])


def test_plan_past_the_onset_names_the_run_the_study_measured(tmp_path, plugins):
    from cavitybench.api.scene import Scene
    from cavitybench.studies.plan import explore_and_plan
    from cavitybench.studies.scenes import cycle_scene

    study = CycleStudy(["cycle-judged"], ra=2.15e6, resolutions={"cycle-judged": [10, 11]},
                       time_steps={"cycle-judged": [1.0, 0.25]}, t_end=0.1,
                       history_interval=2 * math.pi / OMEGA / 64, cycle_tol=1e-5,
                       reference="cycle-reference", reference_resolutions=[10],
                       reference_steps=[1.0])
    runner = Runner(str(tmp_path))
    run_study(study, runner)
    plan = explore_and_plan(cycle_scene(2.15e6), 0.01, runner, explore=False)
    assert plan.mode == "transient (limit cycle)"
    assert (plan.chosen.solver, plan.chosen.resolution) == ("cycle-judged", 10)
    assert plan.chosen.options["dt_factor"] == 0.25  # 0.75 % in frequency; 1.0 gives 3 %
    assert "dt_factor = 0.25" in plan.advice
    assert explore_and_plan(cycle_scene(2.15e6), 0.005, runner, explore=False).chosen is None
    # a steady scene past the conducting onset: refused, with the measured transient run
    steady = Scene(ra=2.15e6, horizontal_walls="conducting")
    refused = explore_and_plan(steady, 0.01, runner, explore=False)
    assert refused.mode == "transient (steady refused)"
    assert "limit cycle: cycle-judged at resolution 10 with dt_factor = 0.25" in refused.advice
