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
or e32 = 0 leaves p undefined. The asymptotic-range check compares GCI32 with r21^p GCI21
(ratio near 1 in the asymptotic range).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ThreeGridResult:
    """The Celik et al. (2008) quantities for one metric."""

    h: tuple[float, float, float]
    f: tuple[float, float, float]
    behaviour: str  # "monotone", "oscillatory", "converged" (e21 = e32 = 0) or "undefined"
    order: float | None
    extrapolated: float | None
    gci_fine: float | None
    asymptotic_ratio: float | None

    @property
    def in_asymptotic_range(self) -> bool | None:
        if self.asymptotic_ratio is None:
            return None
        return abs(self.asymptotic_ratio - 1) < 0.1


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
        return ThreeGridResult(hs, fs, "converged", None, f1, 0.0, None)
    if e21 == 0 or e32 == 0:
        return ThreeGridResult(hs, fs, "undefined", None, None, None, None)
    ratio = e32 / e21
    s = math.copysign(1.0, ratio)
    if s < 0:
        return ThreeGridResult(hs, fs, "oscillatory", None, None, None, None)
    p = abs(math.log(abs(ratio))) / math.log(r21)
    for _ in range(200):
        q = math.log((r21**p - s) / (r32**p - s))
        p_new = abs(math.log(abs(ratio)) + q) / math.log(r21)
        if abs(p_new - p) < 1e-12:
            p = p_new
            break
        p = p_new
    p = min(max(p, p_min), p_max)
    if p == 0:
        return ThreeGridResult(hs, fs, "undefined", p, None, None, None)
    rp = r21**p
    f_ext = (rp * f1 - f2) / (rp - 1)
    gci21 = 1.25 * abs((f1 - f2) / f1) / (rp - 1) if f1 != 0 else None
    gci32 = 1.25 * abs((f2 - f3) / f2) / (r32**p - 1) if f2 != 0 else None
    ratio_a = gci32 / (rp * gci21) if gci21 and gci32 is not None else None
    return ThreeGridResult(hs, fs, "monotone", p, f_ext, gci21, ratio_a)
