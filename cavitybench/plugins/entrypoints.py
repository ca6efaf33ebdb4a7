"""The entry points of cavitybench's groups, read from installed metadata and kept on disk.

Solvers (``cavitybench.solvers``) and study kinds (``cavitybench.studies``) are found through
entry points, so a third-party package plugs in exactly as the built-in ones do. Reading them
takes :mod:`importlib.metadata`, whose import (with :mod:`email`, :mod:`zipfile`, :mod:`csv`)
and scan of every installed distribution cost about 35 ms of every process cavitybench starts:
a tenth of a small run (issue 14), paid again by each run's child process of a study.

:func:`entry_points` keeps what the scan found in a small JSON file, valid for one state of the
import path: the interpreter, each ``sys.path`` entry with its modification time, and the
modification time and size of each ``*.dist-info`` / ``*.egg-info`` directory's
``entry_points.txt`` in it (and of an ``.egg``'s ``EGG-INFO/entry_points.txt``). Installing, removing or
reinstalling a distribution adds or removes a directory, which changes its parent's
modification time (the same rule by which Python's import system notices a new module), and
rewriting an ``entry_points.txt`` in place changes its own; either gives another state, and the
next process scans again. Checking the state costs a listing of each path directory (about
1 ms); a damaged or foreign file is scanned over and replaced. The cache never changes which
class a name loads, only how fast the list is read.

Where: ``CAVITYBENCH_CACHE_DIR``, else ``$XDG_CACHE_HOME/cavitybench``, else
``~/.cache/cavitybench``; ``CAVITYBENCH_CACHE_DIR=`` (empty) turns the cache off. A directory
that cannot be written leaves every process to scan, as without a cache. There is one file
(of a few kB) per interpreter and list of ``sys.path`` entries, so that processes whose paths
differ (a command and its run children, two environments) do not take turns replacing one.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import json
import os
import re
import stat
import sys
from dataclasses import dataclass
from pathlib import Path

from cavitybench.base.atomic import write_text

#: Groups whose entries are kept: every group of this prefix.
PREFIX = "cavitybench."

#: Environment variable naming the cache directory (empty: no cache).
CACHE_ENV = "CAVITYBENCH_CACHE_DIR"

#: Version of the cache file's layout.
FORMAT = 1

#: An entry point's object reference, ``module.path:object.attr`` (the packaging
#: specification's entry points data model; extras in brackets are ignored, as by
#: :meth:`importlib.metadata.EntryPoint.load`).
_VALUE = re.compile(r"(?P<module>[\w.]+)\s*(:\s*(?P<attr>[\w.]+)\s*)?((?P<extras>\[.*\])\s*)?$")

_groups: dict[str, list[tuple[str, str]]] | None = None  # this process's read


@dataclass(frozen=True)
class EntryPoint:
    """One entry point: its ``name``, its object reference ``value`` and its ``group``."""

    name: str
    value: str
    group: str

    def load(self):
        """Import the module the value names and return the object it names."""
        match = _VALUE.match(self.value)
        if match is None:
            raise ValueError(f"entry point {self.name} = {self.value!r}: not module:attr")
        module = importlib.import_module(match.group("module"))
        attrs = filter(None, (match.group("attr") or "").split("."))
        return functools.reduce(getattr, attrs, module)


def entry_points(group: str) -> dict[str, EntryPoint]:
    """name -> :class:`EntryPoint` of ``group`` (a ``cavitybench.`` group), as
    :func:`importlib.metadata.entry_points` would list them (a later entry of one name wins)."""
    global _groups
    if _groups is None:
        _groups = _read()
    return {name: EntryPoint(name, value, group) for name, value in _groups.get(group, [])}


def forget() -> None:
    """Drop this process's read (the next call checks the import path's state again)."""
    global _groups
    _groups = None


def cache_dir() -> Path | None:
    """The cache directory, or None when ``CAVITYBENCH_CACHE_DIR`` is set empty."""
    if CACHE_ENV in os.environ:
        value = os.environ[CACHE_ENV]
        return Path(value) if value else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "cavitybench"


def path_state() -> str:
    """A digest of the import path's state (see the module docstring)."""
    parts = [sys.implementation.cache_tag, sys.prefix, sys.executable]
    for entry in sys.path:
        path = entry or os.getcwd()
        try:
            st = os.stat(path)
        except OSError:
            parts.append(f"{entry}\0-")
            continue
        parts.append(f"{entry}\0{st.st_mtime_ns}")
        if not stat.S_ISDIR(st.st_mode):
            continue
        infos = [os.path.join("EGG-INFO", "entry_points.txt")] if path.endswith(".egg") else []
        try:
            with os.scandir(path) as it:
                infos += sorted(os.path.join(d.name, "entry_points.txt") for d in it
                                if d.name.endswith((".dist-info", ".egg-info")))
        except OSError:
            pass
        for info in infos:
            try:
                info_st = os.stat(os.path.join(path, info))
            except OSError:
                continue
            parts.append(f"{info}\0{info_st.st_mtime_ns}\0{info_st.st_size}")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def _cache_file(directory: Path) -> Path:
    # one file per interpreter and list of path entries, so that two environments never
    # overwrite each other's, nor do the commands and their run children (a console script's
    # sys.path starts with the script's directory, a child's, started with -P, does not)
    key = "\0".join([sys.prefix, sys.executable, *sys.path])
    tag = hashlib.sha256(key.encode()).hexdigest()[:16]
    return directory / f"entry-points-{tag}.json"


def scan() -> dict[str, list[tuple[str, str]]]:
    """group -> [(name, value)] of every ``cavitybench.`` group, from installed metadata."""
    # the entry-point cache spares most processes this import
    from importlib.metadata import entry_points as installed

    found = installed()
    return {group: [(ep.name, ep.value) for ep in found.select(group=group)]
            for group in sorted(found.groups) if group.startswith(PREFIX)}


def _read() -> dict[str, list[tuple[str, str]]]:
    directory = cache_dir()
    if directory is None:
        return scan()
    state = path_state()
    path = _cache_file(directory)
    try:
        data = json.loads(path.read_text())
        if data["format"] == FORMAT and data["state"] == state:
            return {group: [(str(n), str(v)) for n, v in entries]
                    for group, entries in data["groups"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass  # none yet, damaged or foreign: scan and replace it
    groups = scan()
    try:
        write_text(path, json.dumps({"format": FORMAT, "state": state, "groups": groups}))
    except OSError:
        pass  # not writable: every process scans, as without a cache
    return groups
