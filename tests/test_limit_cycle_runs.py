"""A transient run that asks for its limit cycle (scene output ``cycle``, issue 33): the march
stops once the hot-wall Nu has settled, the row carries the cycle's frequency, amplitude and
mean with their spread over cycles, and a run that has not settled by t_end says so in its
status (``not_periodic``)."""

import math

import numpy as np
import pytest
from signal_solvers import SignalSolver

from cavitybench.api.scene import Scene
from cavitybench.api.solver import Progress, Status
from cavitybench.base.errors import InputError
from cavitybench.harness.runner import CYCLE_KIND, Case, row_to_json, run_case
from cavitybench.numerics.march import MarchControl
from cavitybench.plugins import registry

OMEGA, AMPLITUDE, MEAN = 1966.0, 0.05, 6.0


class _Oscillator(SignalSolver):
    """A march of the Stuart-Landau amplitude equation dA/dt = sigma A (1 - A^2 / a^2) as the
    hot-wall Nu = MEAN + A cos(omega t), run through the shared run control: it saturates at
    resolution 10 and grows without bound (the saturation removed) at 11."""

    name = "oscillator"
    description = "test plugin: a Hopf oscillator's Nu history"
    resolution_meaning = "10 saturates, 11 grows"
    min_resolution = 10
    refinement_ladder = (10, 11)

    def step(self, scene, resolution, options):
        return 2 * math.pi / OMEGA / 50

    def signal(self, scene, resolution, options, dt):
        sigma, amp, t = 80.0, 1e-3, 0.0
        while True:
            saturation = (1 - amp ** 2 / AMPLITUDE ** 2) if resolution == 10 else 1.0
            amp *= math.exp(sigma * saturation * dt)
            t += dt
            yield MEAN + amp * math.cos(OMEGA * t)


@pytest.fixture
def oscillator():
    registry.register_solver(_Oscillator)
    yield _Oscillator.name
    registry.unregister_solver(_Oscillator.name)


def _scene(t_end=0.5):
    return Scene(ra=2.15e6, horizontal_walls="conducting", mode="transient", t_end=t_end,
                 history_interval=1e-4, outputs=("metrics", "history", "cycle"))


def test_a_run_stops_on_its_limit_cycle_with_bars(oscillator):
    row, _, _ = run_case(Case(oscillator, _scene(), 10), estimate=None)
    assert row["status"] == "converged" and row["reason"].startswith("periodic from t = ")
    assert row["t_final"] < 0.5  # stopped once settled, before t_end
    assert row["cycle_status"] == "periodic" and row["cycle_cycles"] >= 5
    u = row["uncertainty"]
    assert abs(row["cycle_frequency"] - OMEGA) <= max(u["cycle_frequency"], 1e-6 * OMEGA)
    assert row["cycle_amplitude"] == pytest.approx(AMPLITUDE, rel=2e-3)
    # the mean over whole cycles, not the last sample's value
    assert row["nu_hot_mean"] == pytest.approx(MEAN, rel=1e-6)
    assert row["uncertainty_kind"]["cycle_amplitude"] == CYCLE_KIND
    cycle = row_to_json(row)["cycle"]
    assert cycle["status"] == "periodic" and cycle["frequency_u"] == u["cycle_frequency"]
    assert cycle["nu_hot_mean"] == row["nu_hot_mean"] and cycle["cycles"] == row["cycle_cycles"]


def test_a_run_that_never_settles_is_not_periodic(oscillator):
    row, _, _ = run_case(Case(oscillator, _scene(t_end=0.02), 11), estimate=None)
    assert row["status"] == "not_periodic" and "growing" in row["reason"]
    assert row["cycle_frequency"] is None and row["t_final"] == pytest.approx(0.02, rel=1e-3)


def test_the_control_checks_for_the_cycle_only_when_asked():
    scene = _scene()
    plain = Scene(**{**scene.to_dict(), "outputs": ["metrics", "history"]})
    for sc, stops in ((scene, True), (plain, False)):
        ctl = MarchControl(sc, Progress())
        t = np.arange(1, 4000) * 2e-5
        ended = False
        for ti in t:
            ctl.record(t=ti, nu_hot=MEAN + AMPLITUDE * math.sin(OMEGA * ti), nu_cold=0.0,
                       kinetic_energy=0.0, max_div=0.0)
            if ctl.at_end(ti):
                ended = True
                break
        assert ended is stops and (ctl.status == Status.CONVERGED) is stops


def test_cycle_is_a_transient_output():
    with pytest.raises(InputError, match="'cycle' only with mode = 'transient'"):
        Scene(outputs=("metrics", "cycle"))


def test_a_real_march_that_goes_steady_has_no_cycle():
    """fd at Ra = 1e3 settles to its steady state: no limit cycle, said in the status."""
    scene = Scene(ra=1e3, mode="transient", t_end=0.3, history_interval=0.002,
                  outputs=("metrics", "history", "cycle"))
    row, _, _ = run_case(Case("fd", scene, 11), estimate=None)
    assert row["status"] == "not_periodic" and "no limit cycle" in row["reason"]
    assert row["cycle_status"] in ("steady", "decaying", "too short"), row["cycle_status"]
