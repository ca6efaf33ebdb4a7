"""Solver options: :class:`OptionSpec` declares one, with its type, bounds and role.

A role says what an option is to the harness: :data:`TIME_STEP` (the stability and transient
studies refine it) or :data:`PERFORMANCE` (a knob that must not change the answer beyond its
``invariance_tol``; the conformance kit checks it for every registered solver).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cavitybench.base.errors import InputError

#: Option role: the option sets the time step (the stability study's time-step axis and the
#: transient study's refined-step run find it by this role).
TIME_STEP = "time_step"
#: Option role: a performance knob, which must not change the answer beyond the option's
#: ``invariance_tol`` (the conformance kit checks it for every registered solver).
PERFORMANCE = "performance"
ROLES = (TIME_STEP, PERFORMANCE)


@dataclass(frozen=True)
class OptionSpec:
    """One solver option: its type, default, allowed values and role.

    Parameters
    ----------
    name : str
        Option name, as given on the command line (``--option name=value``).
    default : bool, int, float or str
        The default; its type is the option's type.
    description : str
        One line.
    choices : tuple, optional
        The allowed values, for enumerated options.
    minimum, maximum : float, optional
        Bounds (inclusive) for numeric options.
    added_in : str, optional
        The solver version that introduced the option, when its default reproduces what the
        solver did before: at its default it is then left out of run keys, so the runs stored
        before it stay valid (:meth:`Solver.key_options`).
    role : str, optional
        What the option is to the harness: :data:`TIME_STEP` or :data:`PERFORMANCE`; None for
        an option that changes the discretisation or the model (the answer moves by design).
    refine_factor : float, optional
        For a time-step option: the factor on its value that halves the time step (0.5 for a
        step or a safety factor; 0.1 for the error tolerance of an adaptive integrator).
    invariance_tol : float, optional
        For a performance knob: the largest relative change of the Table 1 metrics it may
        cause (devito's rule: performance knobs never change answers beyond this).
    probe : tuple, optional
        For a performance knob: the values the conformance kit compares with the default
        (default: every other choice, or the other boolean).
    moves_answer : bool
        A numerical knob that the converged answer depends on beyond the resolution (the time
        step of an approximate projection, for instance): reports state its value beside the
        numbers (:meth:`Solver.answer_knobs`).
    """

    name: str
    default: Any
    description: str
    choices: tuple | None = None
    minimum: float | None = None
    maximum: float | None = None
    added_in: str | None = None
    role: str | None = None
    refine_factor: float | None = None
    invariance_tol: float | None = None
    probe: tuple = ()
    moves_answer: bool = False

    def __post_init__(self):
        if self.role is not None and self.role not in ROLES:
            raise ValueError(f"option {self.name}: role {self.role!r} is not one of {ROLES}")
        if self.role == TIME_STEP and not (self.refine_factor and 0 < self.refine_factor < 1):
            raise ValueError(f"time-step option {self.name} needs a refine_factor in (0, 1)")
        if self.role == PERFORMANCE and self.invariance_tol is None:
            raise ValueError(f"performance option {self.name} needs an invariance_tol")
        if self.choices is not None and self.default not in self.choices:
            raise ValueError(f"option {self.name}: default {self.default!r} is not one of "
                             f"its choices {list(self.choices)}")

    @property
    def kind(self) -> type:
        return type(self.default)

    def time_step_value(self, factor: float):
        """The value of this time-step option that multiplies the time step by ``factor``
        (1 gives the default), from :attr:`refine_factor`: value = default x
        refine_factor^(-log2 factor)."""
        if self.role != TIME_STEP:
            raise ValueError(f"option {self.name} does not set the time step")
        return self.parse(self.default * self.refine_factor ** (-math.log2(factor)))

    def probe_values(self) -> tuple:
        """The values a performance check compares with the default."""
        if self.probe:
            return tuple(self.probe)
        if self.choices is not None:
            return tuple(c for c in self.choices if c != self.default)
        if self.kind is bool:
            return (not self.default,)
        return ()

    def allowed(self) -> str:
        if self.choices is not None:
            return f"one of {list(self.choices)}"
        text = {bool: "true or false", int: "an integer", float: "a finite number"}.get(
            self.kind, "a string"
        )
        if self.minimum is not None:
            text += f" >= {self.minimum}"
        if self.maximum is not None:
            text += f" <= {self.maximum}"
        return text

    def parse(self, value: Any) -> Any:
        """The value converted to the option's type and checked; strings are parsed."""
        where = f"option {self.name}"
        try:
            value = _CONVERT.get(self.kind, _to_str)(value)
        except (TypeError, ValueError):
            raise InputError(where, value, self.allowed()) from None
        if (self.kind is float and not np.isfinite(value)
                or self.choices is not None and value not in self.choices
                or self.minimum is not None and value < self.minimum
                or self.maximum is not None and value > self.maximum):
            raise InputError(where, value, self.allowed())
        return value

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "default": self.default,
            "description": self.description,
            "allowed": self.allowed(),
            "role": self.role,
        }


def _to_bool(value) -> bool:
    if isinstance(value, str):
        if value.lower() not in ("true", "false", "1", "0", "yes", "no"):
            raise ValueError
        return value.lower() in ("true", "1", "yes")
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError
    return bool(value)


def _to_int(value) -> int:
    # a bool is no int here, and a float only when it is whole
    if isinstance(value, (str, int, np.integer)) and not isinstance(value, bool):
        return int(value)
    if isinstance(value, float) and value.is_integer():
        return int(value)
    raise ValueError


def _to_float(value) -> float:
    if isinstance(value, bool):
        raise ValueError
    return float(value)


def _to_str(value) -> str:
    if not isinstance(value, str):
        raise ValueError
    return value


#: The parser of each option type (the type of its default).
_CONVERT = {bool: _to_bool, int: _to_int, float: _to_float, str: _to_str}
