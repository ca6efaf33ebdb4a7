import numpy as np
import pytest

from cavitybench.numerics.steady import SteadyStateMonitor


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


def _feed(monitor, signal, dt=1e-3, t_end=2.0):
    """Feed ``signal(t)`` step by step; the time the monitor first calls it steady, or None."""
    t = 0.0
    while t < t_end - 1e-12:
        t += dt
        if monitor.add(t, dt, signal(t)) and monitor.is_steady:
            return t
    return None


def test_batch_means_noise_is_steady_and_its_error_covers_the_mean():
    """White noise around a constant: steady after the minimum 2K windows or soon after,
    and the mean's batch-means standard error is about sigma / sqrt(samples)."""
    from cavitybench.numerics.steady import BatchMeansMonitor

    rng = np.random.default_rng(1)
    noise = rng.normal(0.0, 0.01, 200_000)
    m = BatchMeansMonitor(window=0.025, batches=4)
    t = _feed(m, lambda t: 5.0 + noise[int(round(t * 1000))])
    assert t is not None and t < 0.6
    per_window = 0.01 / np.sqrt(25)  # 25 samples a window
    assert 0.2 * per_window / 2 < m.stderr < 5 * per_window / 2
    assert abs(m.mean - 5.0) < 4 * m.stderr


def test_batch_means_a_drifting_signal_is_never_steady():
    """A linear trend, or a trend under noise smaller than it, never passes: the drift
    between the two halves exceeds the standard error the trend itself inflates."""
    from cavitybench.numerics.steady import BatchMeansMonitor

    assert _feed(BatchMeansMonitor(0.025, 4), lambda t: 1.0 + 0.1 * t) is None
    rng = np.random.default_rng(2)
    noise = rng.normal(0.0, 1e-4, 200_000)
    assert _feed(BatchMeansMonitor(0.025, 4),
                 lambda t: 1.0 + 0.1 * t + noise[int(round(t * 1000))]) is None


def test_batch_means_decaying_transient_stops_once_noise_dominates():
    """exp(-t / 0.05) under noise 1e-3: steady only after the transient has decayed below
    the noise (a few tenths of a time unit), and identical inputs stop identically."""
    from cavitybench.numerics.steady import BatchMeansMonitor

    rng = np.random.default_rng(3)
    noise = rng.normal(0.0, 1e-3, 200_000)

    def signal(t):
        return 2.0 + np.exp(-t / 0.05) + noise[int(round(t * 1000))]

    t1 = _feed(BatchMeansMonitor(0.025, 4), signal)
    t2 = _feed(BatchMeansMonitor(0.025, 4), signal)
    assert t1 == t2 and t1 is not None
    assert np.exp(-(t1 - 0.1) / 0.05) < 1e-2  # the transient at the start of the span is gone


def test_batch_means_a_transient_in_the_first_half_does_not_hide_the_drift():
    """A start-up transient that decays within the first half (3 e^{-t/0.01}) over noise 1e-3:
    with the first half's spread in the drift's error (the criterion before) the run passes
    at t = 0.25 with the transient's tail, e^{-5}, still in the first half; measured against
    the later half's noise the drift waits until both halves are past the transient."""
    from cavitybench.numerics.steady import BatchMeansMonitor

    rng = np.random.default_rng(6)
    noise = rng.normal(0.0, 1e-3, 200_000)

    def signal(t):
        return 3.2 + 3.0 * np.exp(-t / 0.01) + noise[int(round(t * 1000))]

    m = BatchMeansMonitor(0.025, 4)
    t = _feed(m, signal)
    assert t is not None and t > 0.2 + 1e-9  # not at the first chance
    assert m.drift <= m.drift_error and np.exp(-(t - 0.2) / 0.01) < 1e-3
    assert abs(m.mean - 3.2) < 4 * m.stderr


def test_batch_means_without_noise_uses_the_floor():
    from cavitybench.numerics.steady import BatchMeansMonitor

    m = BatchMeansMonitor(0.025, 4, floor=1e-5)
    t = _feed(m, lambda t: 2.0 + np.exp(-t / 0.02))
    assert t is not None and abs(m.mean - 2.0) < 1e-4
