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
or decays (the slope of log A_k per cycle, by least squares, is below ``tol`` in size), the
cycles agree (every T_k, A_k and M_k within ``tol``, relative, of their means), and what is
left of a slow approach is below ``tol`` as well: near a Hopf bifurcation the amplitude
relaxes to its limit at twice the small growth rate, so that five cycles can agree to 1e-3
while the amplitude is still 8 % short (Ra = 2.15e6, conducting walls, tol 1e-3). It is
growing (decaying) when that slope is above ``tol`` (below -``tol``) with A_k rising (falling)
from each cycle to the next over twice as many cycles, where the signal has them, and
irregular otherwise. Reported
over the settled cycles, the earliest from which every later one agrees: the angular
frequency omega = 2 pi / T, the amplitude A and the mean M, each the mean over the settled
cycles with the expanded uncertainty of a mean, k_95 s / sqrt(n) with the Student-t factor
(:func:`cavitybench.numerics.steady.coverage_factor`), or, where the cycles still approach
their limit one way with shrinking steps, that limit extrapolated (:func:`_limit`) with the
extrapolation in its bar; the frequency's bar by the propagation u_omega = omega u_T / T. On an exact limit cycle the cycles differ only by the sampling of the
signal and by what is left of the transient, which is what that spread measures.

A period may hold more than one upward crossing of the mean: where a harmonic outweighs the
fundamental (the wall-mean Nu of a mode whose first-order part nearly cancels over the wall,
as the antisymmetric mode of the adiabatic square at Ra = 1.86e8 gives: 2 omega carries 25-30
times the power of omega), successive crossings alternate between two unequal sub-cycles.
The cycles are then cut at every second (third) crossing, the fewest crossings per cycle for
which the cycles settle (:data:`MAX_CROSSINGS`; :attr:`LimitCycle.crossings_per_cycle`), so
that the period found is the whole one. A quasi-periodic signal settles for none of them.

A signal that is not periodic says why: still growing, decaying, still approaching its
limit (cycles that agree while a slow approach is not over), cycles that disagree
(quasi-periodic or chaotic), no oscillation (steady), or too few cycles to tell.

The extrema of a cycle are refined by a parabola through the largest sample and its two
neighbours, so that a coarsely sampled signal does not lose amplitude to the sampling: on a
sine the amplitude is then low by about 6e-4 at 12 samples a period, 5e-6 at 40 and 1e-8 at
200 (7.6e-3, 2.5e-3 and 3.5e-5 from the largest sample alone; ``tests/test_periodic.py``).
That bias is the same in every cycle, so the spread does not see it; the result carries
:attr:`LimitCycle.samples_per_period` to judge it by.
"""

from __future__ import annotations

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
#: Settled cycles needed before a limit is judged: three blocks of three, to see a drift.
LIMIT_CYCLES = 9
#: Upward crossings of the mean a period may hold (module docstring).
MAX_CROSSINGS = 3
#: Below this amplitude relative to the mean (or to 1 for a mean near 0) a signal is steady.
STEADY_AMPLITUDE = 1e-9

PERIODIC = "periodic"
GROWING = "growing"
DECAYING = "decaying"
#: cycles that agree, but whose slow approach to the limit is not over within the tolerance
APPROACHING = "approaching"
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
    crossings_per_cycle: int = 1  #: upward crossings of the mean in one period

    @property
    def periodic(self) -> bool:
        return self.status == PERIODIC


def crossings(t, y, level: float, band: float) -> np.ndarray:
    """Times of the upward crossings of ``level``, each after the signal was below
    ``level - band`` and before it rises above ``level + band``; the time of each where the
    cubic through the four samples around the last crossing of ``level`` itself crosses it."""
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
    tau = t[k] + frac * (t[k + 1] - t[k])
    # refined on the cubic through the four samples around the crossing (two Newton steps
    # from the linear estimate): a crossing off the signal's inflection point is then
    # placed to O(h^4), not O(h^2)
    inner = (k >= 1) & (k + 2 < t.size)
    j = k[inner][:, None] + np.arange(-1, 3)[None, :]
    ts, ys = t[j], y[j] - level
    x = tau[inner]
    for _ in range(2):
        f, df = _cubic(ts, ys, x)
        x = x - np.where(df != 0, f / np.where(df != 0, df, 1.0), 0.0)
    ok = (x >= t[k[inner]]) & (x <= t[k[inner] + 1])  # a step that left its bracket: kept out
    tau[np.flatnonzero(inner)[ok]] = x[ok]
    return tau


def _cubic(ts, ys, x):
    """The Lagrange cubic through the four points of each row of (ts, ys), and its
    derivative, at x (one value per row)."""
    f = np.zeros_like(x)
    df = np.zeros_like(x)
    for i in range(4):
        others = [m for m in range(4) if m != i]
        den = np.prod([ts[:, i] - ts[:, m] for m in others], axis=0)
        terms = [x - ts[:, m] for m in others]
        f += ys[:, i] * terms[0] * terms[1] * terms[2] / den
        df += ys[:, i] * (terms[1] * terms[2] + terms[0] * terms[2] + terms[0] * terms[1]) / den
    return f, df


def _extremum(t, y, i: int) -> float:
    """The value at the vertex of the parabola through samples i - 1, i, i + 1, a maximum or
    a minimum (the sample itself at an end or on a flat top)."""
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
    """(period, amplitude, mean) of each cycle between successive crossings ``taus``; each
    cycle reads only its own samples (found by bisection), so that a check of a long
    history costs one pass over it."""
    first = np.searchsorted(t, taus[:-1], side="right")  # the first sample after tau_k
    end = np.searchsorted(t, taus[1:], side="left")  # past the last sample before tau_k+1
    periods = np.diff(taus)
    amps, means = np.full(periods.size, np.nan), np.full(periods.size, np.nan)
    for c, (a, b, i, j) in enumerate(zip(taus[:-1], taus[1:], first, end)):
        if j - i < 3:
            continue
        inside = y[i:j]
        # max - min, each at its parabola's vertex
        amps[c] = 0.5 * (_extremum(t, y, i + int(np.argmax(inside)))
                         - _extremum(t, y, i + int(np.argmin(inside))))
        near_t, near_y = t[i - 1:j + 1], y[i - 1:j + 1]  # the samples around both ends
        ts = np.concatenate([[a], t[i:j], [b]])
        ys = np.concatenate([[np.interp(a, near_t, near_y)], inside,
                             [np.interp(b, near_t, near_y)]])
        means[c] = np.trapezoid(ys, ts) / (b - a)
    return periods, amps, means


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
    first = _judge(t, y, taus, cycles, tol)
    for m in range(2, MAX_CROSSINGS + 1):
        if first.status != IRREGULAR or (taus.size - 1) // m < cycles:
            break
        # every m-th crossing, the last one kept: the newest cycles are the ones judged
        found = _judge(t, y, taus[(taus.size - 1) % m::m], cycles, tol, m)
        if found.periodic:
            return found
    return first


def _judge(t, y, taus, cycles: int, tol: float, per: int = 1) -> LimitCycle:
    """:func:`limit_cycle` on the cycles between successive ``taus``, each holding ``per``
    upward crossings of the mean."""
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
    limits = [_limit(v) for v in (p, a, m)]
    left = max(u / max(abs(value), 1e-300) for value, u in limits)
    if left > tol:
        return LimitCycle(APPROACHING,
                          f"still approaching its limit cycle: uncertain by {left:.3g} "
                          f"(relative), more than {tol:g}", n, growth)
    (period, period_u), (amp, amp_u), (mean, mean_u) = limits
    omega = 2 * math.pi / period
    return LimitCycle(PERIODIC, "", n, growth, frequency=omega,
                      frequency_u=omega * period_u / period, amplitude=amp, amplitude_u=amp_u,
                      mean=mean, mean_u=mean_u, settled_at=float(taus[first]),
                      settled_cycles=len(p),
                      samples_per_period=float(period / np.median(np.diff(t))),
                      crossings_per_cycle=per)


def _spread(values) -> float:
    """Largest relative departure of ``values`` from their mean."""
    mean = float(np.mean(values))
    return float(np.max(np.abs(values - mean))) / max(abs(mean), 1e-300)


def _settled_from(periods, amps, means, cycles: int, tol: float) -> int | None:
    """The first cycle from which every later cycle agrees within ``tol`` (at least
    ``cycles`` of them), or None: the spreads of every suffix at once, from its running
    mean, maximum and minimum taken from the end."""
    ok = np.ones(len(periods), bool)
    for v in (periods, amps, means):
        back = np.asarray(v, float)[::-1]
        count = np.arange(1, back.size + 1)
        mean = np.cumsum(back) / count
        top, bottom = np.maximum.accumulate(back), np.minimum.accumulate(back)
        spread = np.maximum(top - mean, mean - bottom) / np.maximum(np.abs(mean), 1e-300)
        ok &= (spread <= tol)[::-1]
    ok[len(ok) - cycles + 1:] = True  # suffixes shorter than ``cycles``: judged by the longer
    if not ok[len(ok) - cycles]:
        return None
    failed = np.flatnonzero(~ok[:len(ok) - cycles + 1])
    return int(failed[-1] + 1) if failed.size else 0


def _limit(values) -> tuple[float, float]:
    """(value, expanded uncertainty) of what the cycles' ``values`` tend to (an infinite
    uncertainty below :data:`LIMIT_CYCLES` values, too few to tell a drift).

    The values are averaged in three equal blocks, so that the sampling's jitter from cycle
    to cycle averages out. Where the block means move one way with a shrinking step, an
    exponential approach (near a Hopf bifurcation the amplitude relaxes at twice the small
    growth rate), the first step standing out of the jitter (three standard errors), the
    limit is extrapolated from the ratio r of the two steps (Aitken): the last block's mean +
    step r / (1 - r), with that extrapolation in the bar. Steps one way that do not shrink
    have no limit in sight (an infinite bar). Otherwise: the mean, with the spread's bar and
    the last step's size."""
    values = np.asarray(values, float)
    if values.size < LIMIT_CYCLES:  # too few to see a drift: not yet settled
        return float(np.mean(values)), math.inf
    parts = np.array_split(values, 3)
    blocks = [float(np.mean(part)) for part in parts]
    d1, d2 = blocks[1] - blocks[0], blocks[2] - blocks[1]
    # a step is a drift where it stands out of the jitter: three standard errors of a
    # difference of two block means, the jitter measured about a straight line (the drift
    # itself would count as noise otherwise)
    k = np.arange(values.size)
    jitter = values - np.polyval(np.polyfit(k, values, 1), k)
    noise = 3.0 * math.sqrt(2.0) * float(np.std(jitter, ddof=2)) / math.sqrt(len(parts[-1]))
    if d1 * d2 > 0 and abs(d1) > noise:
        if abs(d2) >= abs(d1):
            return blocks[2], math.inf
        r = d2 / d1
        rest = d2 * r / (1 - r)
        return blocks[2] + rest, math.hypot(rest, _mean_u(values[-(values.size // 3):]))
    return float(np.mean(values)), math.hypot(_mean_u(values), abs(d2))


def _mean_u(values) -> float:
    """Expanded (95 %) uncertainty of the mean of ``values``."""
    n = len(values)
    return coverage_factor(n) * float(np.std(values, ddof=1)) / math.sqrt(n)


@dataclass
class SpectralPeak:
    """A peak of a signal's power spectrum: angular frequency and power relative to the
    strongest peak."""

    omega: float
    power: float


def spectral_peaks(t, y, fraction: float = 0.5, count: int = 3) -> list[SpectralPeak]:
    """The strongest peaks of the power spectrum of the last ``fraction`` of a signal, the
    strongest first: what a run that never settles oscillates at, and whether a second
    frequency (not a harmonic) grows beside the first. Hann window, zero-padded to four times
    the length, each peak refined by a parabola through the log power of its three bins;
    harmonics of the strongest (within two resolutions of k omega_1), side lobes (within
    three of a peak found) and the band below a fifth of it (the drift of the mean) are left
    out. Resolution: 2 pi / (the span), about 8 a
    unit of time over a span of 0.8."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    if t.size < 16:
        return []
    keep = t >= t[-1] - fraction * (t[-1] - t[0])
    t, y = t[keep], y[keep]
    if t.size < 16:
        return []
    dt = (t[-1] - t[0]) / (t.size - 1)
    uniform = np.linspace(t[0], t[-1], t.size)
    y = np.interp(uniform, t, y)
    y = (y - y.mean()) * np.hanning(y.size)
    n = 4 * y.size
    power = np.abs(np.fft.rfft(y, n)) ** 2
    omega = 2 * np.pi * np.fft.rfftfreq(n, dt)
    inner = np.arange(1, power.size - 1)
    tops = inner[(power[inner] > power[inner - 1]) & (power[inner] >= power[inner + 1])]
    if tops.size == 0:
        return []
    tops = tops[np.argsort(power[tops])[::-1]]
    step = omega[1]

    def refined(i):
        a, b, c = np.log(np.maximum(power[i - 1:i + 2], 1e-300))
        shift = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c < 0 else 0.0
        return omega[i] + shift * step

    first = refined(tops[0])
    peaks = [SpectralPeak(float(first), 1.0)]
    for i in tops[1:]:
        w = refined(i)
        k = round(w / first)
        if w < 0.2 * first or (k >= 2 and abs(w - k * first) <= 2 * 4 * step):
            continue  # the drift of the mean, or a harmonic of the first
        if any(abs(w - p.omega) <= 3 * 4 * step for p in peaks):
            continue  # a side lobe of a peak already found (Hann's are within 3 resolutions)
        peaks.append(SpectralPeak(float(w), float(power[i] / power[tops[0]])))
        if len(peaks) == count:
            break
    return peaks
