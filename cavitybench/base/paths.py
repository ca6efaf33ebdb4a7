"""Paths the user names: checked before any work starts."""

from __future__ import annotations

import os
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
