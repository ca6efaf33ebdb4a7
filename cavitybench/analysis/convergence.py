"""Grid-convergence analysis: observed order, Richardson extrapolation and the grid
convergence index, by the three-grid procedure of Celik et al. (2008), "Procedure for
estimation and reporting of uncertainty due to discretization in CFD applications",
J. Fluids Eng. 130, 078001 (after Roache 1997).

Grids are indexed fine to coarse: h1 < h2 < h3, values f1, f2, f3, ratios r21 = h2/h1,
r32 = h3/h2 (not necessarily equal). With e21 = f2 - f1, e32 = f3 - f2 and s = sign(e32/e21):

    p = | ln|e32/e21| + q(p) | / ln r21,    q(p) = ln((r21^p - s) / (r32^p - s))   (fixed point)
    f_ext = (r21^p f1 - f2) / (r21^p - 1)
    GCI21 = 1.25 |(f1 - f2)/f1| / (r21^p - 1)

s < 0 means oscillatory convergence: p is then not meaningful and is reported as such; e21 = 0
or e32 = 0 leaves p undefined. A positive order exists only when |e32/e21| > ln r32 / ln r21
(the limit of the right-hand side as p -> 0); otherwise the differences do not shrink fast
enough for any order and the sequence is reported as divergent.

The asymptotic-range check (:func:`asymptotic_check`) sets the observed order against the
formal order the solver declares for the metric: with three grids the sequence is in the
asymptotic range when |p_obs - p_formal| <= 0.3 p_formal; with four or more the observed orders
of consecutive triples must also agree within 15 %. (Celik's ratio GCI32 / (r21^p GCI21)
cannot serve: with p from the same three grids it equals f1/f2 identically.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ThreeGridResult:
    """The Celik et al. (2008) quantities for one metric."""

    h: tuple[float, float, float]
    f: tuple[float, float, float]
    #: "monotone", "oscillatory", "divergent", "converged" (e21 = e32 = 0) or "undefined"
    behaviour: str
    order: float | None
    extrapolated: float | None
    gci_fine: float | None


def three_grid(h, f, p_min: float = 0.0, p_max: float = 20.0) -> ThreeGridResult:
    """Observed order, extrapolated value and GCI from three grids (any order of input)."""
    pairs = sorted(zip(h, f))
    (h1, f1), (h2, f2), (h3, f3) = pairs
    if not (h1 < h2 < h3):
        raise ValueError("three distinct mesh sizes are needed")
    r21, r32 = h2 / h1, h3 / h2
    e21, e32 = f2 - f1, f3 - f2
    hs, fs = (h1, h2, h3), (f1, f2, f3)
    if e21 == 0 and e32 == 0:
        return ThreeGridResult(hs, fs, "converged", None, f1, 0.0)
    if e21 == 0 or e32 == 0:
        return ThreeGridResult(hs, fs, "undefined", None, None, None)
    ratio = e32 / e21
    s = math.copysign(1.0, ratio)
    if s < 0:
        return ThreeGridResult(hs, fs, "oscillatory", None, None, None)
    if abs(ratio) <= math.log(r32) / math.log(r21):
        return ThreeGridResult(hs, fs, "divergent", None, None, None)
    p = abs(math.log(abs(ratio))) / math.log(r21)
    for _ in range(200):
        if p <= 0:  # an iterate that reached 0 (round-off differences): no order
            return ThreeGridResult(hs, fs, "undefined", None, None, None)
        try:
            q = math.log((r21**p - s) / (r32**p - s))
        except OverflowError:  # on unequal ratios the iterate can run away: past p_max
            p = p_max
            break
        p_new = abs(math.log(abs(ratio)) + q) / math.log(r21)
        if abs(p_new - p) < 1e-12:
            p = p_new
            break
        p = p_new
    p = min(max(p, p_min), p_max)
    if p == 0:
        return ThreeGridResult(hs, fs, "undefined", p, None, None)
    rp = r21**p
    f_ext = (rp * f1 - f2) / (rp - 1)
    gci21 = 1.25 * abs((f1 - f2) / f1) / (rp - 1) if f1 != 0 else None
    return ThreeGridResult(hs, fs, "monotone", p, f_ext, gci21)


#: Largest |p_obs - p_formal| / p_formal in the asymptotic range.
ORDER_TOLERANCE = 0.3
#: Largest relative difference of the observed orders of consecutive triples.
TRIPLE_AGREEMENT = 0.15


@dataclass(frozen=True)
class AsymptoticCheck:
    """Whether a refinement sequence is in the asymptotic range of its formal order."""

    in_range: bool
    verdict: str  #: one line: why
    triples: tuple  #: the ThreeGridResult of each consecutive triple, coarse to fine


#: Largest ratio of consecutive differences of an exponentially converging sequence.
GEOMETRIC_RATIO = 0.5
#: Relative difference below which two runs agree to round-off.
ROUND_OFF = 1e-11


def asymptotic_check(h, f, p_formal: float, convergence: str = "algebraic") -> AsymptoticCheck:
    """The asymptotic-range check of a sequence of at least three grids (any order given).

    Algebraic convergence: in range when the finest triple converges monotonically with
    |p - p_formal| <= 0.3 p_formal and, with four or more grids, the observed orders of
    consecutive triples agree within 15 % (relative to the larger); an oscillatory,
    divergent or undefined triple is out of range and named. Exponential convergence
    (:func:`exponential_check`): the differences between consecutive grids shrink
    geometrically, with no order to compare.
    """
    pts = sorted(zip(h, f), reverse=True)  # coarse to fine
    if len(pts) < 3:
        raise ValueError("an asymptotic check needs at least three grids")
    if convergence == "exponential":
        return exponential_check([p[1] for p in pts])
    return _algebraic_check(pts, p_formal)


def _algebraic_check(pts: list, p_formal: float) -> AsymptoticCheck:
    """:func:`asymptotic_check` of points (h, f), coarse to fine, converging algebraically."""
    triples = tuple(three_grid([p[0] for p in pts[k:k + 3]], [p[1] for p in pts[k:k + 3]])
                    for k in range(len(pts) - 2))
    for res in triples:
        if res.behaviour == "converged":
            continue
        if res.behaviour != "monotone":
            return AsymptoticCheck(False, f"{res.behaviour} on a triple", triples)
    finest = triples[-1]
    if finest.behaviour == "converged":
        return AsymptoticCheck(True, "converged to round-off", triples)
    p = finest.order
    if abs(p - p_formal) > ORDER_TOLERANCE * p_formal:
        return AsymptoticCheck(False, f"observed order {p:.3g} against formal {p_formal:g}",
                               triples)
    orders = [t.order for t in triples if t.order is not None]
    for a, b in zip(orders, orders[1:]):
        if abs(a - b) > TRIPLE_AGREEMENT * max(a, b):
            return AsymptoticCheck(False, f"orders of consecutive triples disagree "
                                          f"({a:.3g}, {b:.3g})", triples)
    return AsymptoticCheck(True, f"observed order {p:.3g}, formal {p_formal:g}", triples)


def exponential_check(f) -> AsymptoticCheck:
    """Whether values ``f`` (coarse to fine) converge exponentially: each difference between
    consecutive grids at most :data:`GEOMETRIC_RATIO` of the one before, until they agree to
    round-off (:data:`ROUND_OFF` relative), after which they only have to stay there."""
    scale = max(abs(v) for v in f) or 1.0
    d = [abs(b - a) for a, b in zip(f, f[1:])]
    ratios = []
    for a, b in zip(d, d[1:]):
        if b <= ROUND_OFF * scale:
            continue  # at round-off: nothing left to shrink
        if b > GEOMETRIC_RATIO * a:
            return AsymptoticCheck(False, f"differences {a:.2g} then {b:.2g}: not shrinking "
                                          f"geometrically (ratio {b / a:.2g})", ())
        ratios.append(b / a)
    if not ratios:
        return AsymptoticCheck(True, "converged to round-off", ())
    return AsymptoticCheck(True, "exponential: each difference "
                           + ", then ".join(f"{r:.2g}" for r in ratios) + " of the one before",
                           ())

