"""The one grammar of command-line values, shared by every command and documented once.

Numbers (``--ra``, ``--pr``, ``--snapshots``, time-step factors)::

    LIST  := ITEM ("," ITEM)*
    ITEM  := NUMBER | A ":" B ":log" | A ":" B ":" N ":log" | A ":" B ":" N ":lin"

``A:B:log`` is one value per decade from A to B, ``A:B:N:log`` and ``A:B:N:lin`` N values
spaced logarithmically or linearly; ranges and single values mix (``1e3,1e5:1e7:log``).

Resolutions (``--resolution``, ``--resolutions``)::

    SPEC  := ENTRY ("," ENTRY)*
    ENTRY := N ("/" N)*              every solver
           | NAME "=" N ("/" N)*     one solver (overrides the entry for every solver)

``81`` (every solver at 81), ``fd=81,fem=32`` (one each), ``41,81,161`` or ``41/81/161`` (a
ladder for every solver), ``fd=21/41/81,fem=8/16`` (a ladder each). A command that runs one
resolution per solver takes one value per solver; a refinement takes a ladder.

Per-solver numbers (``--time-steps`` of cycle)::

    SPEC  := ENTRY ("," ENTRY)*
    ENTRY := NAME "=" NUMBER ("/" NUMBER)*

``fem=1e-4/5e-5,fd=1e-6`` (the values of each solver's time-step option).

Per-resolution numbers (``--ra-start`` of onset)::

    SPEC  := NUMBER | N "=" NUMBER ("," N "=" NUMBER)*

One number for every resolution, or one for each (``80=1.72e8,96=1.75e8``).

Choices (``--walls`` of sweep)::

    LIST  := NAME ("," NAME)*        each NAME one of the allowed ones

Duplicates are dropped, the order kept (``adiabatic,conducting``).

Every error is an :class:`~cavitybench.base.errors.InputError` naming the option, the value and what
is allowed.
"""

from __future__ import annotations

import math

import numpy as np

from cavitybench.base.errors import InputError
from cavitybench.plugins import registry

NUMBERS_ALLOWED = ("a number, or a comma-separated list of numbers and ranges A:B:log (per "
                   "decade), A:B:N:log, A:B:N:lin")
RESOLUTIONS_ALLOWED = ("N, N1/N2/..., or NAME=N1/N2/... entries separated by commas "
                       "(81; fd=81,fem=32; 41,81,161; fd=21/41/81,fem=8/16)")

#: The most values one list or range may expand to.
MAX_VALUES = 1000


def _number(text: str, field: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(field, text, NUMBERS_ALLOWED) from None
    if not math.isfinite(value):
        raise InputError(field, text, "finite numbers")
    return value


def _range(text: str, field: str) -> list[float]:
    parts = [p.strip() for p in text.split(":")]
    kind = parts[-1]
    if kind not in ("log", "lin") or len(parts) not in (3, 4) or (len(parts) == 3
                                                                 and kind == "lin"):
        raise InputError(field, text, NUMBERS_ALLOWED)
    a, b = _number(parts[0], field), _number(parts[1], field)
    if kind == "log" and (a <= 0 or b <= 0):
        raise InputError(field, text, "log ranges with positive ends")
    if len(parts) == 3:
        n = int(round(math.log10(b / a))) + 1
    else:
        try:
            n = int(parts[2])
        except ValueError:
            raise InputError(field, text, NUMBERS_ALLOWED) from None
    if not 1 <= n <= MAX_VALUES:
        raise InputError(field, text, f"a range of 1 to {MAX_VALUES} values")
    vals = np.geomspace(a, b, n) if kind == "log" else np.linspace(a, b, n)
    return [float(f"{v:.6g}") for v in vals]


def parse_numbers(text: str, field: str = "--ra", minimum: float | None = None,
                  exclusive: bool = False) -> list[float]:
    """The values of a number list (the grammar above), each checked against ``minimum``
    (``exclusive``: strictly above it)."""
    values: list[float] = []
    for item in (t.strip() for t in str(text).split(",")):
        if not item:  # "1e3,,1e4" or "": a value lost in typing, not a shorter list
            raise InputError(field, text, f"{NUMBERS_ALLOWED} (no empty entries)")
        values += _range(item, field) if ":" in item else [_number(item, field)]
        if len(values) > MAX_VALUES:
            raise InputError(field, text, f"at most {MAX_VALUES} values")
    if not values:
        raise InputError(field, text, NUMBERS_ALLOWED)
    if minimum is not None:
        for v in values:
            if v < minimum or (exclusive and v == minimum):
                raise InputError(field, v, f"values {'>' if exclusive else '>='} {minimum:g}")
    return values


def parse_number(text: str, field: str = "--ra", minimum: float | None = None,
                 exclusive: bool = False) -> float:
    """Exactly one value of the number grammar."""
    values = parse_numbers(text, field, minimum, exclusive)
    if len(values) != 1:
        raise InputError(field, text, "one number")
    return values[0]


PER_RESOLUTION_ALLOWED = "a number, or N=NUMBER for each resolution (80=1.72e8,96=1.75e8)"


def parse_per_resolution(text: str, field: str, minimum: float | None = None,
                         exclusive: bool = False) -> float | dict[str, float]:
    """One number, or ``{resolution (as text): number}`` from ``N=X,N=X`` (see above)."""
    text = str(text)
    if "=" not in text:
        return parse_number(text, field, minimum, exclusive)
    out: dict[str, float] = {}
    for entry in (t.strip() for t in text.split(",")):
        res, sep, value = entry.partition("=")
        res = res.strip()
        if not sep or not res.isdigit() or res in out:
            raise InputError(field, text, PER_RESOLUTION_ALLOWED)
        out[str(int(res))] = parse_number(value.strip(), field, minimum, exclusive)
    return out


def _ints(text: str, field: str) -> list[int]:
    try:
        out = [int(t) for t in text.split("/")]
    except ValueError:
        raise InputError(field, text, RESOLUTIONS_ALLOWED) from None
    return out


class ResolutionSpec:
    """A parsed resolution specification: a ladder for every solver and per-solver ones."""

    def __init__(self, every: list[int], per_solver: dict[str, list[int]], text: str,
                 field: str):
        self.every, self.per_solver, self.text, self.field = every, per_solver, text, field

    @classmethod
    def parse(cls, text: str | None, field: str = "--resolution") -> "ResolutionSpec":
        every: list[int] = []
        per: dict[str, list[int]] = {}
        for entry in (t.strip() for t in (text or "").split(",")):
            if not entry:
                continue
            name, sep, value = entry.rpartition("=")
            if sep and not name.strip():
                raise InputError(field, entry, RESOLUTIONS_ALLOWED)
            target = per.setdefault(name.strip(), []) if sep else every
            target += _ints(value.strip(), field)
        return cls(every, per, text or "", field)

    def check_solvers(self, solvers: list[str]) -> None:
        for name in self.per_solver:
            if name not in solvers:
                raise InputError(f"{self.field} solver", name, f"one of {solvers}")

    def ladder(self, solver: str) -> list[int] | None:
        """The resolutions given for ``solver`` (its own entry, else the common one), or None."""
        return self.per_solver.get(solver) or self.every or None

    def single(self, solvers: list[str]) -> dict[str, int | None]:
        """One resolution per solver (None: the solver's default)."""
        self.check_solvers(solvers)
        out = {}
        for s in solvers:
            ladder = self.ladder(s)
            if ladder is not None and len(ladder) != 1:
                raise InputError(self.field, self.text, f"one resolution for {s}")
            out[s] = None if ladder is None else ladder[0]
        return out

    def ladders(self, solvers: list[str], minimum_length: int = 1) -> dict[str, list[int] | None]:
        """A ladder per solver (None: the solver's own refinement ladder)."""
        self.check_solvers(solvers)
        out = {s: self.ladder(s) for s in solvers}
        for s, ladder in out.items():
            if ladder is not None and len(ladder) < minimum_length:
                raise InputError(self.field, self.text,
                                 f"at least {minimum_length} resolutions for {s}")
        return out


def parse_per_solver_numbers(text: str | None, field: str, solvers: list[str],
                             minimum: float = 0.0) -> dict[str, list[float]]:
    """``NAME=V/V,NAME=V`` (the grammar above): {solver: [value, ...]}, each value above
    ``minimum``, each name one of ``solvers``."""
    out: dict[str, list[float]] = {}
    for entry in (t.strip() for t in (text or "").split(",")):
        if not entry:
            continue
        name, sep, values = entry.partition("=")
        if not sep or not name.strip():
            raise InputError(field, entry, "NAME=V1/V2/... entries separated by commas "
                             "(fem=1e-4/5e-5,fd=1e-6)")
        if name.strip() not in solvers:
            raise InputError(f"{field} solver", name.strip(), f"one of {solvers}")
        out[name.strip()] = [parse_number(v, field, minimum, exclusive=True)
                             for v in values.split("/")]
    return out


def parse_options(pairs) -> dict[str, str]:
    """``--option KEY=VALUE`` pairs (the values are parsed by the solver's OptionSpec)."""
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise InputError("--option", pair, "KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


def parse_solvers(text: str | None) -> list[str]:
    """``--solvers a,b``: registered names, checked (default: every available solver that
    runs no external code, :func:`cavitybench.plugins.registry.default_solvers`)."""
    if text is None:
        return registry.default_solvers()
    solvers = list(dict.fromkeys(s.strip() for s in text.split(",") if s.strip()))
    if not solvers:
        raise InputError("--solvers", text, "at least one solver name")
    for s in solvers:
        registry.get_solver_class(s)
    return solvers


def parse_choices(text: str, field: str, allowed) -> list[str]:
    """A comma-separated list drawn from ``allowed`` (module docstring, "Choices")."""
    items = list(dict.fromkeys(w.strip() for w in text.split(",") if w.strip()))
    for item in items or [text]:
        if item not in allowed:
            raise InputError(field, item, f"a list drawn from {list(allowed)}")
    return items


def parse_fraction(text: str, field: str = "--tolerance") -> float:
    """A fraction (0.005) or a percentage (0.5%) strictly between 0 and 1."""
    text = str(text).strip()
    try:
        value = float(text[:-1]) / 100 if text.endswith("%") else float(text)
    except ValueError:
        raise InputError(field, text, "a fraction (0.005) or a percentage (0.5%)") from None
    if not 0 < value < 1:
        raise InputError(field, text, "between 0 and 100 %")
    return value
