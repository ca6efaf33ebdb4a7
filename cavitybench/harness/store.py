"""The result store: one tidy row per run, failures included, written atomically.

Layout of a store directory::

    runs/<key>.json      one row (the commit marker of a run)
    runs/<key>.npz       the run's arrays (:mod:`cavitybench.api.arrays`)
    studies/<stem>.json  stored studies (:mod:`cavitybench.studies.base`)
    checkpoints/<key>.npz  the saved state of a marching run not yet ended
                         (:mod:`cavitybench.api.checkpoint`)

``key`` is a content hash of what determines the run (solver, solver version, resolution,
options, scene), so a repeated command finds finished runs and reuses them. Every file goes
through the one atomic writer (:mod:`cavitybench.base.atomic`): a reader sees a row whole or not at
all, a writer killed half-way leaves only a temporary file that readers ignore, and concurrent
writers never touch each other's files (two writers of the same key write the same content).

A store heals: a row or an array file that cannot be read (truncated, empty, garbage) is
named in one warning line on stderr and moved, with its run's other file, to
``quarantine/`` inside the store; the run then counts as not stored, so the next study that
needs it recomputes it, and nothing else is touched. A row whose array file has vanished is
set aside the same way.

Rows have one shape, whichever way they come (fresh from a run or read back): the row codec
(:func:`encode_row`, :func:`decode_row`) stores dicts and lists as JSON text, flattens the
options into ``option_<name>`` columns a pandas user can filter on, and decodes to plain Python
values with None where a value does not exist (never NaN). Rows written by an older layout
(:data:`ROW_LAYOUT_VERSION`) are migrated when read.

A row file is that flat row as one JSON object. Stores written before were Parquet
(``runs/<key>.parquet``); they are read as they are (through pyarrow, imported only then).
JSON costs a run process nothing to write: pyarrow's first table alone made a run 75 MB
larger in resident memory than its solve (FEM, 30^2), and pandas added 0.2 s of import to
every child process of a study. :meth:`ResultStore.load` gives the tidy DataFrame.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from cavitybench.base.atomic import write_bytes

#: Version of the row layout, stored in every row as ``schema_version``. Not part of run
#: keys: a layout change migrates old rows on read and never invalidates a run.
ROW_LAYOUT_VERSION = 2

#: Version of what a run key hashes; bumping it would orphan every stored run.
KEY_VERSION = 1

#: Row fields stored as JSON text.
JSON_COLUMNS = ("scene", "options", "run_extra", "uncertainty", "uncertainty_kind", "limits",
                "discretisation")

#: Prefix of the flattened option columns.
OPTION_PREFIX = "option_"


def run_key(solver: str, solver_version: str, resolution: int, options: dict,
            scene_key: str, repeat: int = 0) -> str:
    """Content hash (hex, 20 characters) of what determines a run.

    ``repeat`` > 0 marks a timing repeat of the same run (its own row); 0 leaves the key as
    it always was.
    """
    data = {"solver": solver, "solver_version": solver_version,
            "resolution": int(resolution), "options": options,
            "scene": json.loads(scene_key), "schema": KEY_VERSION}
    if repeat:
        data["repeat"] = int(repeat)
    payload = json.dumps(data, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


# ---------------------------------------------------------------------------- the row codec
def plain(value):
    """A stored value as plain Python: numpy scalars unwrapped, NaN and inf as None."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def encode_row(row: dict) -> dict:
    """The flat, Parquet-ready form of a row: JSON text for dicts and lists, one
    ``option_<name>`` column per option."""
    flat = {}
    for k, v in row.items():
        if isinstance(v, (dict, list, tuple)):
            flat[k] = json.dumps(v, sort_keys=True, default=float)
        else:
            flat[k] = plain(v)
    for name, value in (row.get("options") or {}).items():
        if isinstance(value, (bool, int, float, str)):
            flat[OPTION_PREFIX + name] = value
    return flat


def decode_row(flat: dict) -> dict:
    """A row as plain Python values (JSON columns parsed, None for missing), whatever layout
    it was written with."""
    out = {k: plain(v) for k, v in flat.items()}
    for k in JSON_COLUMNS:
        if isinstance(out.get(k), str):
            out[k] = json.loads(out[k])
    for name, value in (out.get("options") or {}).items():  # layout 1 had no option columns
        out.setdefault(OPTION_PREFIX + name, value)
    return out


def normalise_row(row: dict) -> dict:
    """A fresh row in the shape a stored one is read back in."""
    return decode_row(encode_row(row))


class ResultStore:
    """A directory of run rows. ``ResultStore(path)`` creates it if needed."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.runs = self.root / "runs"
        self.runs.mkdir(parents=True, exist_ok=True)

    def _row_path(self, key: str) -> Path:
        return self.runs / f"{key}.json"

    def _legacy_row_path(self, key: str) -> Path:
        return self.runs / f"{key}.parquet"

    def has(self, key: str) -> bool:
        return self._row_path(key).exists() or self._legacy_row_path(key).exists()

    def write(self, row: dict, arrays: dict | None = None) -> None:
        """Store a run: its arrays first, then the row (the row marks the run as finished)."""
        key = row["key"]
        row = {"has_arrays": bool(arrays), **row}
        if arrays:
            buf = io.BytesIO()
            np.savez_compressed(buf, **{k: np.asarray(v) for k, v in arrays.items()})
            write_bytes(self.runs / f"{key}.npz", buf.getvalue())
        text = json.dumps(encode_row(row), sort_keys=True, allow_nan=False)
        write_bytes(self._row_path(key), text.encode())

    def _read_flat(self, key: str) -> dict:
        path = self._row_path(key)
        if path.exists():
            flat = json.loads(path.read_text())
            if not isinstance(flat, dict):
                raise ValueError("a row file holds one JSON object")
            return flat
        # stores written before rows were JSON (Parquet through pandas/pyarrow)
        import pyarrow.parquet as pq  # pyarrow: only for stores written before rows were JSON

        return pq.read_table(self._legacy_row_path(key)).to_pylist()[0]

    def quarantine(self, key: str, why: str) -> None:
        """Move the files of run ``key`` to ``quarantine/`` (one warning line): the run is
        recomputed when a study needs it again."""
        folder = self.root / "quarantine"
        folder.mkdir(exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%S")
        for path in (self._row_path(key), self._legacy_row_path(key), self.runs / f"{key}.npz"):
            if path.exists():
                os.replace(path, folder / f"{path.name}.{stamp}")
        print(f"warning: store {self.root}: run {key} set aside in quarantine/ ({why}); it "
              "will be recomputed", file=sys.stderr)

    def get(self, key: str) -> dict | None:
        """The decoded row of ``key``, or None (also for a damaged row, which is set aside)."""
        if not self.has(key):
            return None
        try:
            row = decode_row(self._read_flat(key))
        except Exception as exc:  # any unreadable file: pyarrow, OSError, JSON, missing keys
            self.quarantine(key, f"unreadable row: {type(exc).__name__}")
            return None
        if row.get("has_arrays") and not (self.runs / f"{key}.npz").exists():
            self.quarantine(key, "its array file is missing")
            return None
        return row

    def records(self, keys=None) -> list[dict]:
        """Decoded rows: of ``keys`` (in their order, missing ones left out), or of every run."""
        keys = self.keys() if keys is None else list(dict.fromkeys(keys))
        return [row for row in map(self.get, keys) if row is not None]

    def finished(self, key: str) -> dict | None:
        """The row of a run that is stored whole (its row readable and its array file opens),
        or None: what a study reuses instead of running the case again."""
        row = self.get(key)
        path = self.runs / f"{key}.npz"
        if row is None or not path.exists():
            return row
        try:
            with np.load(path) as data:
                data.files  # reads the zip directory: a truncated file fails here
        except Exception as exc:
            self.quarantine(key, f"unreadable arrays: {type(exc).__name__}")
            return None
        return row

    def arrays(self, key: str) -> dict[str, np.ndarray]:
        """The run's stored arrays ({} where it has none; a damaged file is set aside with
        its row, and {} returned)."""
        path = self.runs / f"{key}.npz"
        if not path.exists():
            return {}
        try:
            with np.load(path) as data:
                return {k: data[k] for k in data.files}
        except Exception as exc:  # truncated or garbage npz
            self.quarantine(key, f"unreadable arrays: {type(exc).__name__}")
            return {}

    def keys(self) -> list[str]:
        return sorted({p.stem for pattern in ("*.json", "*.parquet")
                       for p in self.runs.glob(pattern) if not p.name.startswith(".")})

    def load(self):
        """Every finished run as one tidy DataFrame: one row per run, options as
        ``option_<name>`` columns, JSON columns as text (temporary files ignored)."""
        import pandas as pd  # pandas: only for a DataFrame

        flat = [encode_row(r) for r in self.records()]
        return pd.DataFrame(flat) if flat else pd.DataFrame()
