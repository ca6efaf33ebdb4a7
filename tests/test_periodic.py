"""The periodic-state criterion (:mod:`cavitybench.numerics.periodic`) on signals whose answer
is known: a sine, a Stuart-Landau saturation, a growing and a decaying oscillation, two
incommensurate frequencies, noise, a steady signal and a short one."""

import math

import numpy as np
import pytest

from cavitybench.numerics import periodic
from cavitybench.numerics.periodic import crossings, limit_cycle

OMEGA = 1966.0  # about the first Hopf pair of the conducting square (issue 33)


def _t(periods: float, per_period: int = 40, omega: float = OMEGA):
    return np.linspace(0.0, periods * 2 * math.pi / omega, int(periods * per_period) + 1)


@pytest.mark.parametrize("per_period", [12.3, 40.3, 200.3])
def test_a_sine_gives_its_frequency_amplitude_and_mean(per_period):
    """Sampled out of step with the period, so each cycle's crossings and extrema fall
    elsewhere between samples."""
    t = np.arange(0.0, 30 * 2 * math.pi / OMEGA, 2 * math.pi / OMEGA / per_period)
    y = 8.5 + 0.03 * np.sin(OMEGA * t + 0.4)
    lc = limit_cycle(t, y)
    assert lc.periodic, lc.reason
    assert lc.samples_per_period == pytest.approx(per_period, rel=1e-4)
    # the crossings' sampling error is what the spread over cycles measures
    assert abs(lc.frequency - OMEGA) <= lc.frequency_u
    # the parabolic extrema: an error of order (omega h)^4, 6e-4 at 12 samples a period
    # (7.6e-3 from the largest sample alone)
    assert abs(lc.amplitude / 0.03 - 1) < {12.3: 1e-3, 40.3: 1e-5, 200.3: 2e-8}[per_period]
    assert abs(lc.mean / 8.5 - 1) < 1e-7
    assert lc.settled_cycles >= periodic.DEFAULT_CYCLES and lc.settled_at < t[-1] / 2


def test_crossings_off_the_inflection_point_are_placed_on_a_cubic():
    """With a harmonic the mid-level crossing is no longer the inflection point: linear
    interpolation between samples then jitters the period by about 1e-5 at 40 samples a
    period (a bar of 1.0e-5, an error of 7.2e-7); the cubic through four samples brings both
    under 2e-7."""
    t = np.arange(0.0, 30 * 2 * math.pi / OMEGA, 2 * math.pi / OMEGA / 40.3)
    y = 8.5 + 0.03 * np.sin(OMEGA * t + 0.4) + 0.01 * np.sin(2 * OMEGA * t + 1.0)
    lc = limit_cycle(t, y, tol=1e-3)
    assert lc.periodic and abs(lc.frequency / OMEGA - 1) < 2e-7 and lc.frequency_u < 2e-7 * OMEGA


def test_the_bars_are_student_t_means_over_cycles():
    """k_95 s / sqrt(n): over 4 cycles t(0.975, 3) = 3.182."""
    assert periodic._mean_u(np.array([1.0, 2.0, 3.0, 4.0])) == pytest.approx(
        3.182446 * np.std([1, 2, 3, 4], ddof=1) / 2, rel=1e-6)


def test_a_stuart_landau_saturation_settles_after_its_growth():
    """A^2 growing as a logistic curve (the amplitude of a supercritical Hopf bifurcation):
    growing while it grows, periodic once it has saturated, settled after the growth."""
    sigma, amp = 60.0, 0.05  # growth rate and saturated amplitude
    t = _t(120, 50)
    a = amp / np.sqrt(1 + (amp ** 2 / 1e-6 - 1) * np.exp(-2 * sigma * t))
    y = 5.0 + a * np.cos(OMEGA * t)
    early = limit_cycle(t[t < 0.09], y[t < 0.09])
    assert early.status == periodic.GROWING, early.reason
    lc = limit_cycle(t, y)
    assert lc.periodic, lc.reason
    assert abs(lc.amplitude / amp - 1) < 1e-3 and abs(lc.frequency / OMEGA - 1) < 1e-3
    # the amplitude is within 1e-3 of its saturation from t = 0.1168 on
    assert 0.1168 < lc.settled_at < 0.1168 + 2 * 2 * math.pi / OMEGA


def test_a_slow_approach_near_the_bifurcation_is_not_taken_for_the_cycle():
    """Near a Hopf bifurcation the amplitude relaxes at twice the small growth rate
    (sigma = 3.5, omega = 1966 at Ra = 2.15e6, conducting walls): five cycles then agree to
    1e-4 while the amplitude is still 3e-4 short. The criterion waits until what is left,
    extrapolated from the block means, is within tol, and its bar covers the rest."""
    sigma, amp = 3.5, 0.37
    t = np.arange(0.0, 2.0, 2 * math.pi / OMEGA / 40.3)
    a = amp / np.sqrt(1 + 3.0 * np.exp(-2 * sigma * t))  # from half the amplitude
    y = 8.27 + a * np.cos(OMEGA * t)
    for end in (1.0, 1.2, 1.3):
        early = limit_cycle(t[t <= end], y[t <= end], tol=1e-4)
        assert early.status == periodic.APPROACHING and "approaching" in early.reason, end
    lc = limit_cycle(t[t <= 1.5], y[t <= 1.5], tol=1e-4)
    assert lc.periodic and abs(lc.amplitude - amp) <= lc.amplitude_u <= 1e-4 * amp


@pytest.mark.parametrize("rate,status", [(+30.0, periodic.GROWING), (-30.0, periodic.DECAYING)])
def test_a_growing_or_decaying_oscillation_is_not_periodic(rate, status):
    t = _t(40)
    lc = limit_cycle(t, 2.0 + 0.1 * np.exp(rate * t) * np.sin(OMEGA * t))
    assert lc.status == status and lc.frequency is None
    assert lc.growth == pytest.approx(rate * 2 * math.pi / OMEGA, rel=0.05)


def test_two_incommensurate_frequencies_are_irregular():
    t = _t(60, 60)
    y = 3.0 + 0.05 * np.sin(OMEGA * t) + 0.02 * np.sin(OMEGA * math.sqrt(2) * 0.61 * t)
    lc = limit_cycle(t, y)
    assert lc.status == periodic.IRREGULAR and "differ" in lc.reason


@pytest.mark.parametrize("weak", [0.2, 0.05])
def test_a_period_with_two_crossings_of_the_mean_is_one_cycle(weak):
    """cos(2 w t) + weak cos(w t + 0.7): the harmonic outweighs the fundamental (as in the
    wall-mean Nu of the adiabatic square's antisymmetric mode), so the upward crossings of
    the mean alternate between two unequal sub-cycles. The cycle is every second crossing:
    frequency w, amplitude half the whole peak-to-peak, mean 0."""
    w = 3950.0
    t = np.linspace(0.0, 40 * 2 * math.pi / w, 40 * 300 + 1)
    y = 35.0 + 0.01 * (np.cos(2 * w * t) + weak * np.cos(w * t + 0.7))
    found = limit_cycle(t, y, tol=1e-5)
    assert found.periodic and found.crossings_per_cycle == 2, found.reason
    assert found.frequency == pytest.approx(w, rel=1e-7)
    fine = np.linspace(0.0, 2 * math.pi / w, 200001)
    whole = 0.01 * (np.cos(2 * w * fine) + weak * np.cos(w * fine + 0.7))
    assert found.amplitude == pytest.approx(0.5 * np.ptp(whole), rel=1e-6)
    assert found.mean == pytest.approx(35.0, abs=1e-9)
    # a plain sine stays one crossing a cycle
    assert limit_cycle(t, np.sin(w * t), tol=1e-5).crossings_per_cycle == 1


def test_noise_makes_no_crossings_of_its_own_and_widens_the_bars():
    rng = np.random.default_rng(7)
    t = _t(40, 200)
    clean = 4.0 + 0.1 * np.sin(OMEGA * t)
    noisy = clean + 0.003 * rng.standard_normal(t.size)
    period = 2 * math.pi / OMEGA
    found, exact = crossings(t, noisy, 4.0, 0.02), crossings(t, clean, 4.0, 0.02)
    assert found.size == exact.size == 39  # at T, 2T, ..., 39T
    # each shifted by about noise / slope = 0.003 / (0.1 omega), 0.5 % of a period
    assert np.max(np.abs(found - exact)) < 0.03 * period
    lc = limit_cycle(t, noisy, tol=0.05)
    assert lc.periodic, lc.reason
    assert abs(lc.frequency / OMEGA - 1) <= 2 * lc.frequency_u / OMEGA
    assert lc.frequency_u > limit_cycle(t, clean).frequency_u


def test_steady_and_short_signals_say_so():
    t = _t(30)
    assert limit_cycle(t, np.full(t.size, 4.5)).status == periodic.STEADY
    assert limit_cycle(t[:50], 1 + 0.1 * np.sin(OMEGA * t[:50])).status == periodic.TOO_SHORT
    assert limit_cycle(t[:5], t[:5]).status == periodic.TOO_SHORT
    with pytest.raises(ValueError, match="cycles"):
        limit_cycle(t, t, cycles=1)


def test_crossings_interpolate_between_samples():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    y = np.array([-1.0, -1.0, 1.0, 1.0, -1.0, 3.0])
    assert np.allclose(crossings(t, y, 0.0, 0.5), [1.5, 4.25])


def test_spectral_peaks_find_a_second_frequency_and_skip_harmonics():
    from cavitybench.numerics.periodic import spectral_peaks

    t = np.arange(0, 0.8, 5e-5)
    y = 8 + 0.3 * np.cos(1975 * t) + 0.02 * np.cos(2 * 1975 * t + 1) + 0.01 * np.cos(1683 * t)
    peaks = spectral_peaks(t, y)
    assert peaks[0].omega == pytest.approx(1975, rel=1e-5) and peaks[0].power == 1.0
    # the second is the 1683 component (power (0.01 / 0.3)^2), not the harmonic at 3950
    assert peaks[1].omega == pytest.approx(1683, rel=1e-4)
    assert peaks[1].power == pytest.approx((0.01 / 0.3) ** 2, rel=0.05)
    assert all(abs(p.omega - 3950) > 50 for p in peaks)
    assert spectral_peaks(t[:10], y[:10]) == []
    assert spectral_peaks([], []) == []  # a run without a history
