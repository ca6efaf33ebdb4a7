import numpy as np
import pytest

from cavitybench.steady import SteadyStateMonitor


def test_exponential_approach_is_steady_when_rate_below_tol():
    """u = 1 + e^{-k t}: relative change per unit time ~ k e^{-k t}; steady once < tol."""
    k, tol = 10.0, 1e-5
    mon = SteadyStateMonitor(tol, window=0.02)
    t_steady = None
    for t in np.arange(0, 3, 0.001):
        val = 1 + np.exp(-k * t)
        if mon.update(t, np.array([val]), np.array([val]), val):
            t_steady = t
            break
    assert t_steady is not None
    # the measured rate is the window-averaged derivative over the scale max(|u|, 1) = 1+e^-kt
    predicted = np.log(k / tol) / k  # k e^{-kt} = tol
    assert t_steady == pytest.approx(predicted, abs=0.03)


def test_any_component_keeps_it_unsteady():
    mon = SteadyStateMonitor(1e-3, window=0.01)
    for t in np.arange(0, 1, 0.001):
        # u, T constant; Nu oscillates: never steady
        steady = mon.update(t, np.ones(3), np.ones(3), 5 + 0.1 * np.sin(50 * t))
        assert not steady
    assert mon.components["nu"] > 1e-3 and mon.components["u"] == 0


def test_rest_state_is_steady():
    mon = SteadyStateMonitor(1e-8, window=0.01)
    results = [mon.update(t, np.zeros(4), np.ones(4), 1.0) for t in np.arange(0, 0.05, 0.005)]
    assert results[-1] and not results[0]
