"""Paths and names: checked before any work starts, and before any file is named by them.

- :func:`writable_directory`: a folder the user names (``--store``, ``--out``);
- :func:`file_name`: the one name check, for every name that becomes part of a file name (a
  study's name and its record's stem, a solver's name);
- :func:`checked_key`: a run key, wherever a store takes one.

A store or a solvers file can come from elsewhere, so a name read from one is checked as
strictly as one typed on the command line: none can reach outside its folder.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from cavitybench.base.errors import InputError


def writable_directory(path: str, field: str) -> Path:
    """``path`` as a directory that exists or can be made, and can be written to; an
    InputError naming ``field`` otherwise (before any work starts)."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".probe-"):
            pass
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise InputError(field, str(path), f"a directory that can be created and written "
                                           f"({why})") from None
    if not os.access(p, os.W_OK):
        raise InputError(field, str(path), "a writable directory")
    return p


#: What a name in a file name may be: letters, digits, '.', '_', '-'; not starting with '.'
#: or '-' (no hidden files, no options), at most 100 characters. No '/' and no '..' alone.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,99}")

#: A run key: 20 lowercase hex digits (:func:`cavitybench.harness.store.run_key`).
KEY_PATTERN = re.compile(r"[0-9a-f]{20}")


def file_name(name, field: str) -> str:
    """``name`` if it is safe as (part of) a file name (:data:`NAME_PATTERN`); an
    InputError naming ``field`` otherwise."""
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise InputError(field, name, "letters, digits, '.', '_' and '-' (at most 100, not "
                                      "starting with '.' or '-')")
    return name


def checked_key(key, field: str = "run key") -> str:
    """``key`` if it is a run key (:data:`KEY_PATTERN`); an InputError naming ``field``
    otherwise."""
    if not isinstance(key, str) or not KEY_PATTERN.fullmatch(key):
        raise InputError(field, key, "20 lowercase hex digits (as `cavitybench run --json` "
                                     "prints it)")
    return key
