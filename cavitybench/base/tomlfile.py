"""TOML as the project reads it: scene files and solvers files, which may come from elsewhere.

:func:`load_toml` turns every way a TOML text can fail into one
:class:`~cavitybench.base.errors.InputError`: a syntax error, nesting too deep for the parser
(``[[[[...`` two hundred thousand deep), and an integer too large to be a float (``ra = 1``
and 400 zeros): every number the project reads becomes a float.
"""

from __future__ import annotations

import sys
import tomllib

from cavitybench.base.errors import InputError

#: The deepest nesting of arrays and tables accepted; the project's files nest two deep.
MAX_DEPTH = 32


def load_toml(text: str, field: str, where: str) -> dict:
    """The table of ``text``; an InputError naming ``field`` and ``where`` otherwise."""
    if _depth_bound(text) > MAX_DEPTH:
        raise InputError(field, where, f"TOML nested at most {MAX_DEPTH} deep")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(field, where, f"valid TOML ({exc})") from None
    except RecursionError:  # a nesting the bound above did not see
        raise InputError(field, where, f"TOML nested at most {MAX_DEPTH} deep") from None
    _check_numbers(data, field, where, [])
    return data


def _depth_bound(text: str) -> int:
    """An upper bound of the nesting depth: the most brackets and braces open at once,
    strings included (which only makes the bound larger). Linear, no recursion."""
    depth = deepest = 0
    for ch in text:
        if ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth = max(depth - 1, 0)
    return deepest


def _check_numbers(value, field: str, where: str, path: list) -> None:
    if isinstance(value, bool):
        return
    if isinstance(value, int):
        if abs(value) > sys.float_info.max:
            name = ".".join(map(str, path)) or "a value"
            raise InputError(f"{field} {where}: {name}", f"an integer of {len(str(value))} "
                             "digits", "a number within the float range (about 1.8e308)")
        return
    if isinstance(value, dict):
        for k, v in value.items():
            _check_numbers(v, field, where, path + [k])
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _check_numbers(v, field, where, path + [i])
