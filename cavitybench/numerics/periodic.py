"""The one periodic-state criterion: whether a time signal (the hot-wall mean Nusselt number
of a transient run) has settled on a limit cycle, and its frequency, amplitude and mean there
(issue 33).

The signal is cut into cycles at its upward crossings of its mean level, found with a
hysteresis band so that noise does not make crossings of its own (a Schmitt trigger). Each
cycle k from crossing tau_k to tau_{k+1} gives

    T_k = tau_{k+1} - tau_k                        (period)
    A_k = (max - min) / 2 over the cycle           (amplitude: half the peak-to-peak)
    M_k = (1 / T_k) * integral of the signal       (mean over the whole cycle)

The signal is periodic when, over the last ``cycles`` cycles, the amplitude no longer grows
or decays (the slope of log A_k per cycle, by least squares, is below ``tol`` in size) and
the cycles agree: every T_k, A_k and M_k within ``tol`` (relative) of their means. It is
growing (decaying) when that slope is above ``tol`` (below -``tol``) with A_k rising (falling)
from each cycle to the next over twice as many cycles, where the signal has them, and
irregular otherwise. Reported
over the settled cycles, the earliest from which every later one agrees: the angular
frequency omega = 2 pi / mean(T_k), the amplitude mean(A_k) and the mean mean(M_k), each with
the expanded uncertainty of a mean over cycles, k_95 s / sqrt(n) with the Student-t factor
(:func:`cavitybench.numerics.steady.coverage_factor`); the frequency's by the propagation
u_omega = omega u_T / T. On an exact limit cycle the cycles differ only by the sampling of the
signal and by what is left of the transient, which is what that spread measures.

A signal that is not periodic says why: still growing, decaying, cycles that disagree
(quasi-periodic or chaotic), no oscillation (steady), or too few cycles to tell.

The extrema of a cycle are refined by a parabola through the largest sample and its two
neighbours, so that a coarsely sampled signal does not lose amplitude to the sampling: on a
sine the amplitude is then low by about 6e-4 at 12 samples a period, 5e-6 at 40 and 1e-8 at
200 (7.6e-3, 2.5e-3 and 3.5e-5 from the largest sample alone; ``tests/test_periodic.py``).
That bias is the same in every cycle, so the spread does not see it; the result carries
:attr:`LimitCycle.samples_per_period` to judge it by.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from cavitybench.numerics.steady import coverage_factor

#: Cycles that must agree for a signal to be periodic.
DEFAULT_CYCLES = 5
#: Relative agreement of those cycles and the largest growth of the amplitude per cycle.
DEFAULT_TOL = 1e-3
#: Half-width of the hysteresis band, as a fraction of the last cycles' half range.
HYSTERESIS = 0.2
#: Below this amplitude relative to the mean (or to 1 for a mean near 0) a signal is steady.
STEADY_AMPLITUDE = 1e-9

PERIODIC = "periodic"
GROWING = "growing"
DECAYING = "decaying"
IRREGULAR = "irregular"  #: cycles that do not agree: quasi-periodic, chaotic, or a drift
STEADY = "steady"
TOO_SHORT = "too short"


@dataclass(frozen=True)
class LimitCycle:
    """What :func:`limit_cycle` found. Values are None unless ``status`` is periodic."""

    status: str
    reason: str
    cycles: int  #: cycles found in the signal
    growth: float | None  #: slope of log amplitude per cycle over the last cycles
    frequency: float | None = None  #: angular frequency, per unit of the signal's time
    frequency_u: float | None = None
    amplitude: float | None = None
    amplitude_u: float | None = None
    mean: float | None = None
    mean_u: float | None = None
    settled_at: float | None = None  #: start of the first settled cycle
    settled_cycles: int = 0
    samples_per_period: float | None = None  #: the period over the median sample spacing

    @property
    def periodic(self) -> bool:
        return self.status == PERIODIC


def crossings(t, y, level: float, band: float) -> np.ndarray:
    """Times of the upward crossings of ``level``, each after the signal was below
    ``level - band`` and before it rises above ``level + band``; the time of each by linear
    interpolation between the samples around the last crossing of ``level`` itself."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    low, high = np.flatnonzero(y < level - band), np.flatnonzero(y > level + band)
    if not low.size or not high.size:
        return np.empty(0)
    events = np.concatenate([low, high])
    kinds = np.concatenate([np.zeros(low.size, int), np.ones(high.size, int)])
    order = np.argsort(events, kind="stable")
    events, kinds = events[order], kinds[order]
    rise = events[1:][(kinds[1:] == 1) & (kinds[:-1] == 0)]  # first high sample after a low
    below = np.flatnonzero(y <= level)
    k = below[np.searchsorted(below, rise) - 1]  # the last sample at or under the level
    frac = (level - y[k]) / (y[k + 1] - y[k])
    return t[k] + frac * (t[k + 1] - t[k])


def _extremum(t, y, i: int) -> float:
    """The value at the vertex of the parabola through samples i - 1, i, i + 1 (the sample
    itself at an end or on a flat top)."""
    if i <= 0 or i >= y.size - 1:
        return float(y[i])
    (t0, t1, t2), (y0, y1, y2) = t[i - 1:i + 2], y[i - 1:i + 2]
    # divided differences: y = y1 + b (s - t1) + c (s - t1)^2 near t1
    d01, d12 = (y1 - y0) / (t1 - t0), (y2 - y1) / (t2 - t1)
    c = (d12 - d01) / (t2 - t0)
    if c == 0:
        return float(y1)
    b = d01 + c * (t1 - t0)
    return float(y1 - b * b / (4 * c))


def cycle_values(t, y, taus) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(period, amplitude, mean) of each cycle between successive crossings ``taus``."""
    periods, amps, means = [], [], []
    for a, b in itertools.pairwise(taus):
        inside = np.flatnonzero((t > a) & (t < b))
        if inside.size < 3:
            periods.append(b - a)
            amps.append(np.nan)
            means.append(np.nan)
            continue
        ts = np.concatenate([[a], t[inside], [b]])
        ys = np.concatenate([[np.interp(a, t, y)], y[inside], [np.interp(b, t, y)]])
        top = inside[np.argmax(y[inside])]
        bottom = inside[np.argmin(y[inside])]
        # max - min, the min as minus the max of -y
        amps.append(0.5 * (_extremum(t, y, top) + _extremum(t, -y, bottom)))
        means.append(np.trapezoid(ys, ts) / (b - a))
        periods.append(b - a)
    return np.array(periods), np.array(amps), np.array(means)


def limit_cycle(t, y, cycles: int = DEFAULT_CYCLES, tol: float = DEFAULT_TOL) -> LimitCycle:
    """Whether the signal ``y(t)`` has settled on a limit cycle, and its frequency, amplitude
    and mean there (module docstring)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    ok = np.isfinite(t) & np.isfinite(y)
    t, y = t[ok], y[ok]
    if cycles < 2:
        raise ValueError(f"cycles must be at least 2, got {cycles}")
    if t.size < 8:
        return LimitCycle(TOO_SHORT, f"{t.size} samples", 0, None)
    # the level and band from the last part of the signal, where a limit cycle would be
    tail = y[t >= t[0] + 0.5 * (t[-1] - t[0])]
    half_range = 0.5 * float(np.ptp(tail))
    scale = max(abs(float(np.mean(tail))), 1.0)
    if half_range <= STEADY_AMPLITUDE * scale:
        return LimitCycle(STEADY, f"no oscillation: half range {half_range:.3g}", 0, None)
    level = 0.5 * (float(tail.max()) + float(tail.min()))
    taus = crossings(t, y, level, HYSTERESIS * half_range)
    n = max(taus.size - 1, 0)
    if n < cycles:
        return LimitCycle(TOO_SHORT, f"{n} cycles, {cycles} needed", n, None)
    periods, amps, means = cycle_values(t, y, taus)
    if not np.all(np.isfinite(amps[-cycles:])):
        return LimitCycle(TOO_SHORT, "fewer than 3 samples in a cycle", n, None)
    last = amps[-cycles:]
    growth = float(np.polyfit(np.arange(cycles), np.log(last), 1)[0])
    first = _settled_from(periods, amps, means, cycles, tol) if abs(growth) <= tol else None
    if first is None:
        # growth only where the amplitude rises (falls) cycle after cycle, over twice the
        # cycles where there are: a beat between two frequencies also changes it over a
        # few cycles, but not for long in one direction
        trend = np.diff(amps[-min(2 * cycles, n):])
        if growth > tol and np.all(trend > 0):
            return LimitCycle(GROWING, f"amplitude grows {growth:.3g} per cycle", n, growth)
        if growth < -tol and np.all(trend < 0):
            return LimitCycle(DECAYING, f"amplitude decays {-growth:.3g} per cycle", n, growth)
        spread = max(_spread(v[-cycles:]) for v in (periods, amps, means))
        return LimitCycle(IRREGULAR, f"the last {cycles} cycles differ by {spread:.3g} "
                          f"(relative), more than {tol:g}", n, growth)
    p, a, m = periods[first:], amps[first:], means[first:]
    k = len(p)
    omega = 2 * math.pi / float(np.mean(p))
    return LimitCycle(PERIODIC, "", n, growth, frequency=omega,
                      frequency_u=omega * _mean_u(p) / float(np.mean(p)),
                      amplitude=float(np.mean(a)), amplitude_u=_mean_u(a),
                      mean=float(np.mean(m)), mean_u=_mean_u(m), settled_at=float(taus[first]),
                      settled_cycles=k,
                      samples_per_period=float(np.mean(p) / np.median(np.diff(t))))


def _spread(values) -> float:
    """Largest relative departure of ``values`` from their mean."""
    mean = float(np.mean(values))
    return float(np.max(np.abs(values - mean))) / max(abs(mean), 1e-300)


def _settled_from(periods, amps, means, cycles: int, tol: float) -> int | None:
    """The first cycle from which every later cycle agrees within ``tol`` (at least
    ``cycles`` of them), or None."""
    n = len(periods)
    first = None
    for start in range(n - cycles, -1, -1):
        if all(_spread(v[start:]) <= tol for v in (periods, amps, means)):
            first = start
        else:
            break
    return first


def _mean_u(values) -> float:
    """Expanded (95 %) uncertainty of the mean of ``values``."""
    n = len(values)
    return coverage_factor(n) * float(np.std(values, ddof=1)) / math.sqrt(n)
