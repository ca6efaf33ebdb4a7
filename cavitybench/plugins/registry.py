"""Solver discovery through the entry-point group ``cavitybench.solvers``.

Listing names reads installed package metadata only (:mod:`cavitybench.plugins.entrypoints`, which
keeps what it read for the next process); a solver class is imported when it is
first asked for, and a plugin whose import fails is listed as unavailable with the reason.
:func:`register_solver` adds a solver by hand (notebooks, tests); it takes precedence over an
entry point of the same name. External programs join through a solvers file named explicitly
(:mod:`cavitybench.plugins.command`); their names may not shadow an installed solver's. A solver
whose external program is missing (:meth:`cavitybench.api.solver.Solver.unavailable`) is listed
as unavailable with the reason, which says how to install it.
"""

from __future__ import annotations

import traceback
from dataclasses import dataclass

from cavitybench.api.solver import Solver
from cavitybench.base.errors import InputError
from cavitybench.plugins import entrypoints

GROUP = "cavitybench.solvers"

_manual: dict[str, type[Solver]] = {}
_loaded: dict[str, "SolverEntry"] = {}


@dataclass
class SolverEntry:
    """A registry entry: the class when it loaded, or why it did not."""

    name: str
    target: str
    cls: type[Solver] | None = None
    reason: str = ""

    @property
    def available(self) -> bool:
        return self.cls is not None

    def info(self) -> dict:
        base = {"name": self.name, "available": self.available, "reason": self.reason,
                "entry_point": self.target}
        if self.cls is not None:
            base.update(self.cls.info())
            base["name"] = self.name
        return base


def _entry_points() -> dict:
    return entrypoints.entry_points(GROUP)


def _command_solvers() -> dict:
    """The solvers of the solvers file named by ``CAVITYBENCH_SOLVERS_FILE``
    (:mod:`cavitybench.plugins.command`); none without one."""
    # a solvers file is read only when one is named
    from cavitybench.plugins.command import command_solvers, solvers_file

    found = command_solvers()
    for name in found:
        if name in _entry_points():
            raise InputError(f"solvers file {solvers_file()}: solvers.{name}", name,
                             "a name no installed solver has")
    return found


def solver_names() -> list[str]:
    """Names of every registered solver (available or not); imports no solver."""
    return sorted(set(_entry_points()) | set(_manual) | set(_command_solvers()))


def register_solver(cls: type[Solver], name: str | None = None) -> type[Solver]:
    """Register a solver class by hand (usable as a decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Solver)):
        raise TypeError(f"{cls!r} is not a cavitybench.Solver subclass")
    key = name or cls.name
    _manual[key] = cls
    _loaded.pop(key, None)
    return cls


def registered_by_hand(name: str) -> bool:
    """True for a solver registered in this process only (a child process cannot see it)."""
    return name in _manual and name not in _entry_points()


def unregister_solver(name: str) -> None:
    """Remove a solver registered by hand."""
    _manual.pop(name, None)
    _loaded.pop(name, None)


def entry(name: str) -> SolverEntry:
    """The registry entry of ``name``, loading its class on first use."""
    if name in _loaded:
        return _loaded[name]
    commands = _command_solvers()
    if name in _manual:
        result = SolverEntry(name, f"{_manual[name].__module__}.{_manual[name].__qualname__}",
                             _manual[name])
    elif name in commands and name not in _entry_points():
        # a solvers file is read only when one is named
        from cavitybench.plugins.command import solvers_file

        result = SolverEntry(name, f"solvers file {solvers_file()}", commands[name])
    else:
        eps = _entry_points()
        if name not in eps:
            raise InputError("solver", name, f"one of {solver_names()}")
        ep = eps[name]
        result = SolverEntry(name, ep.value)
        try:
            cls = ep.load()
            if not (isinstance(cls, type) and issubclass(cls, Solver)):
                raise TypeError(f"{ep.value} is not a cavitybench.Solver subclass")
            missing = cls.unavailable()
            if missing:
                result.reason = missing
            else:
                result.cls = cls
        except Exception as exc:  # a broken plugin is listed, not fatal
            last = traceback.format_exception_only(type(exc), exc)[-1].strip()
            result.reason = f"import failed: {last}"
    _loaded[name] = result
    return result


def forget_loaded() -> None:
    """Drop the loaded entries and the entry points read (after the solvers file or the
    installed packages changed)."""
    _loaded.clear()
    entrypoints.forget()


def entries() -> list[SolverEntry]:
    return [entry(name) for name in solver_names()]


def available_solvers() -> list[str]:
    return [e.name for e in entries() if e.available]


def default_solvers() -> list[str]:
    """The studies' default solver set: every available solver but those that run an
    external code (:attr:`cavitybench.api.solver.Solver.external`)."""
    return [e.name for e in entries() if e.available and not e.cls.external]


def get_solver_class(name: str) -> type[Solver]:
    """The solver class; InputError if unknown or unavailable."""
    e = entry(name)
    if not e.available:
        raise InputError("solver", name, f"an available solver ({e.name} is unavailable: "
                         f"{e.reason}); available: {available_solvers()}")
    return e.cls


def from_name(name: str) -> Solver:
    """A solver instance by registry name."""
    return get_solver_class(name)()


def preferred_solver(job: str, available: list[str]) -> str:
    """The first available solver that declares itself preferred for ``job``
    (:attr:`Solver.preferred_for`), else the first available solver."""
    for name in available:
        if job in get_solver_class(name).preferred_for:
            return name
    if not available:
        raise InputError("solvers", available, "at least one available solver")
    return available[0]
