"""The Hopf study (issue 33): A^2 against Ra is a line through the onset for a supercritical
bifurcation, its intercept and the frequency there judged against the onset of the runs' own
eigenvalues; checked on the normal form, where the answer is known exactly."""

import math

import numpy as np
import pytest
from signal_solvers import SignalSolver

from cavitybench.base.errors import InputError
from cavitybench.plugins import registry
from cavitybench.studies.base import Runner, run_study
from cavitybench.studies.hopf import HopfStudy, hopf_result, line_fit, zero_of

RA_C, OMEGA_C, MEAN = 2.0e6, 2000.0, 8.0


def _normal_form(ra: float, sign: float) -> tuple[float, float, float]:
    """(growth rate, saturated A^2, frequency) of dA/dt = s A - l A^3 with s linear in Ra;
    ``sign`` -1 makes A^2 fall with Ra (as a subcritical branch's would)."""
    mu = ra / RA_C - 1
    growth = 4000.0 * mu
    a2 = 0.01 * (mu if sign > 0 else 0.04 - mu if sign < 0 else mu + 0.02)
    return growth, a2, OMEGA_C * (1 + 0.05 * mu)


class _HopfOscillator(SignalSolver):
    """Nu = MEAN + A cos(omega t) with A marched by the normal form's exact step, from 0.8 of
    its saturated amplitude; it records the growth rate and frequency it starts with as the
    spectral solver's perturbed start does. Resolution 10: supercritical, 11: A^2 falling,
    12: A^2 rising but vanishing 2 % below the onset (a cycle below Ra_c)."""

    name = "hopf-oscillator"
    description = "test plugin: the Hopf normal form's Nu history"
    resolution_meaning = "10 supercritical, 11 falling amplitude, 12 cycle below the onset"
    min_resolution = 10
    refinement_ladder = (10, 11, 12)

    def _form(self, scene, resolution):
        return _normal_form(scene.ra, {10: 1.0, 11: -1.0, 12: 0.0}[resolution])

    def step(self, scene, resolution, options):
        return 2 * math.pi / self._form(scene, resolution)[2] / 64

    def extra(self, scene, resolution, options):
        growth, _, omega = self._form(scene, resolution)
        return {"eigenvalue": [growth, omega]}

    def signal(self, scene, resolution, options, dt):
        _, a2, omega = self._form(scene, resolution)
        rate, lam = 2 * 200.0, 200.0 / a2  # approach rate fixed: each run settles alike
        amp, t = 0.8 * math.sqrt(a2), 0.0
        e = math.exp(rate * dt)
        while True:
            # exact solution of dA/dt = (rate / 2) A - lam A^3 over one step
            amp = amp * math.sqrt(e / (1 + 2 * lam * amp ** 2 * (e - 1) / rate))
            t += dt
            yield MEAN + amp * math.cos(omega * t)


@pytest.fixture
def oscillator():
    registry.register_solver(_HopfOscillator)
    yield _HopfOscillator.name
    registry.unregister_solver(_HopfOscillator.name)


def test_the_zero_of_a_line_and_its_bar():
    x = np.array([1.0, 2.0, 3.0, 4.0])
    exact = line_fit(x, 2 * (x - 0.5))
    assert zero_of(exact, 4)[0] == pytest.approx(0.5, abs=1e-12)
    assert zero_of(exact, 4)[1] < 1e-10
    rng = np.random.default_rng(3)
    covered = 0
    for _ in range(400):  # the 95 % bar covers the true zero about 95 % of the time
        fit = line_fit(x, 2 * (x - 0.5) + 0.1 * rng.standard_normal(4))
        x0, u = zero_of(fit, 4)
        covered += abs(x0 - 0.5) <= u
    assert 0.92 <= covered / 400 <= 0.98
    assert zero_of(line_fit(x[:2], [1.0, 3.0]), 2)[1] is None  # two points: no bar


def test_the_study_finds_the_onset_of_the_normal_form(tmp_path, oscillator):
    ras = [2.02e6, 2.04e6, 2.06e6, 2.08e6]
    study = HopfStudy(ras, oscillator, 10, t_end=0.5, history_interval=2e-5, cycle_tol=1e-6)
    record, report = run_study(study, Runner(str(tmp_path)))
    from cavitybench.harness.store import ResultStore

    res = hopf_result(ResultStore(tmp_path).records(record.keys))
    assert all(p["status"] == "converged" for p in res["points"])
    for p, ra in zip(res["points"], ras):
        assert p["amplitude"] ** 2 == pytest.approx(_normal_form(ra, 1)[1], rel=1e-4)
    assert res["ra_h"] == pytest.approx(RA_C, rel=1e-5)
    assert res["own"]["ra_c"] == pytest.approx(RA_C, rel=1e-9)
    assert res["omega_h"] == pytest.approx(OMEGA_C, rel=1e-5)
    assert res["kind"] == "supercritical"
    check = res["checks"][0]
    assert check["ra_ok"] and check["omega_ok"] and abs(check["ra_error"]) < 1e-5
    table = next(t for t in report.tables if t.title == "Hopf consistency")
    assert table.rows[0][4] == "yes" and table.rows[0][8] == "yes"
    assert report.figures  # A^2 and the frequency against Ra


@pytest.mark.parametrize("resolution", [11, 12], ids=["falling", "below-the-onset"])
def test_a_cycle_that_does_not_vanish_at_the_onset_is_subcritical(tmp_path, oscillator,
                                                                  resolution):
    study = HopfStudy([2.02e6, 2.04e6, 2.06e6], oscillator, resolution, t_end=0.5,
                      history_interval=2e-5, cycle_tol=1e-6)
    _, report = run_study(study, Runner(str(tmp_path)))
    assert any("The bifurcation is subcritical" in line for line in report.intro)
    assert any("hysteresis" in line for line in report.intro)


def test_bad_hopf_input_is_refused_before_any_run():
    with pytest.raises(InputError, match="--ra"):
        HopfStudy([2.1e6])
    with pytest.raises(InputError, match="start"):
        HopfStudy([2.1e6, 2.2e6], options={"start": "sideways"})
