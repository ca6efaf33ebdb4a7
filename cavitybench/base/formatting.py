"""How numbers and Rayleigh numbers are printed in reports, tables and file names.

The bottom of the package: it imports nothing of cavitybench, so every study and report module
can use it without importing another study.
"""

from __future__ import annotations

import math


def missing(value) -> bool:
    """True for None and non-finite floats (how stored rows mark a value that does not exist)."""
    return value is None or (isinstance(value, float) and not math.isfinite(value))


def fmt(value, digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits in fixed notation; '—' when missing."""
    if missing(value):
        return "—"
    value = float(value)
    if value == 0:
        return "0"
    mag = math.floor(math.log10(abs(value)))
    decimals = max(0, digits - 1 - mag) if abs(value) < 1e5 else 0
    return f"{value:.{min(decimals, 6)}f}"


def fmt_int(value) -> str:
    """An integer count from a row (stored as float beside missing values), '' if missing."""
    if missing(value):
        return ""
    return str(int(value))


def fmt_error(value, ref: float, decimals: int = 3) -> str:
    """The relative error of ``value`` against ``ref`` in percent, signed; '—' when missing."""
    if missing(value) or missing(ref) or ref == 0:
        return "—"
    return f"{100 * (float(value) / ref - 1):+.{decimals}f}"


def ra_tag(ra: float) -> str:
    """Ra in the one notation of reports and file names: 1e5 for 100000, 2e8, 3.5e4, 0."""
    if ra <= 0:
        return "0"
    mant, exp = f"{ra:.6e}".split("e")
    mant = mant.rstrip("0").rstrip(".")
    return f"{mant}e{int(exp)}"


def duration(seconds: float) -> str:
    """A time span in the unit a reader takes in at a glance: 42 s, 3.5 min, 1.4 h, 2.1 days."""
    if seconds < 10:
        return f"{seconds:.2g} s"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.2g} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.2g} h"
    return f"{seconds / 86400:.2g} days"
