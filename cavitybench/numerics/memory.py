"""Returning freed memory to the operating system (peak resident memory is a measured cost).

glibc keeps freed heap blocks for reuse; the temporaries of a solver's setup (sparse-pattern
construction, element assembly) leave the resident set high until the process ends unless the
heap is trimmed. ``malloc_trim(0)`` releases every free page back to the system, in the middle
of the heap too (glibc >= 2.8, malloc(3)); elsewhere this is a no-op.
"""

from __future__ import annotations

import ctypes
import ctypes.util

__all__ = ["release_freed_memory", "limit_heap_retention"]

_trim = None
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # mallopt(3) parameter numbers


def _libc():
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    except OSError:
        return None


def limit_heap_retention(threshold: int = 1 << 20) -> bool:
    """Serve every allocation above ``threshold`` bytes by its own mapping, returned to the
    system when freed, and trim the heap's free top above it (mallopt(3)).

    glibc's default raises the mapping threshold to the size of any mapped block freed, up to
    32 MiB, so that the large temporaries of a Newton step (sparse data arrays of 10-20 MiB)
    move into the heap after the first few and stay resident when freed. Fixing the threshold
    keeps them out: measured on the FEM run at 64^2, peak memory 405 MiB against 360 MiB.
    True where glibc took both settings.
    """
    libc = _libc()
    if libc is None or not hasattr(libc, "mallopt"):
        return False
    return bool(libc.mallopt(_M_MMAP_THRESHOLD, threshold)
                and libc.mallopt(_M_TRIM_THRESHOLD, threshold))


def release_freed_memory() -> bool:
    """Give freed heap memory back to the system; True where glibc did so."""
    global _trim
    if _trim is None:
        libc = _libc()
        _trim = getattr(libc, "malloc_trim", False) if libc is not None else False
    return bool(_trim and _trim(0))
