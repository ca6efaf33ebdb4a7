"""The result store: one tidy row per run, failures included, written atomically.

Layout of a store directory::

    runs/<key>.parquet   one row (the commit marker of a run)
    runs/<key>.npz       the run's arrays (profiles, wall Nu, history, fields if asked)

``key`` is a content hash of what determines the run (solver, solver version, resolution,
options, scene, schema version), so a repeated command finds finished runs and reuses them.
Each file is written to a temporary name in the same directory and moved into place with
``os.replace`` (atomic on POSIX): a reader sees a row whole or not at all, a writer killed
half-way leaves only a temporary file that readers ignore, and concurrent writers never touch
each other's files (two writers of the same key write the same content).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

#: Bumped when the row layout changes.
SCHEMA_VERSION = 1


def run_key(solver: str, solver_version: str, resolution: int, options: dict,
            scene_key: str, repeat: int = 0) -> str:
    """Content hash (hex, 20 characters) of what determines a run.

    ``repeat`` > 0 marks a timing repeat of the same run (its own row); 0 leaves the key as
    it always was.
    """
    data = {"solver": solver, "solver_version": solver_version,
            "resolution": int(resolution), "options": options,
            "scene": json.loads(scene_key), "schema": SCHEMA_VERSION}
    if repeat:
        data["repeat"] = int(repeat)
    payload = json.dumps(data, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()[:20]


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=path.suffix, dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


class ResultStore:
    """A directory of run rows. ``ResultStore(path)`` creates it if needed."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.runs = self.root / "runs"
        self.runs.mkdir(parents=True, exist_ok=True)

    def _row_path(self, key: str) -> Path:
        return self.runs / f"{key}.parquet"

    def has(self, key: str) -> bool:
        return self._row_path(key).exists()

    def write(self, row: dict, arrays: dict | None = None) -> None:
        """Store a run: its arrays first, then the row (the row marks the run as finished)."""
        key = row["key"]
        if arrays:
            buf = io.BytesIO()
            np.savez_compressed(buf, **{k: np.asarray(v) for k, v in arrays.items()})
            _atomic_write_bytes(self.runs / f"{key}.npz", buf.getvalue())
        buf = io.BytesIO()
        _row_frame(row).to_parquet(buf, index=False)
        _atomic_write_bytes(self._row_path(key), buf.getvalue())

    def get(self, key: str) -> dict | None:
        path = self._row_path(key)
        if not path.exists():
            return None
        return _clean(pd.read_parquet(path).iloc[0].to_dict())

    def arrays(self, key: str) -> dict[str, np.ndarray]:
        path = self.runs / f"{key}.npz"
        if not path.exists():
            return {}
        with np.load(path) as data:
            return {k: data[k] for k in data.files}

    def keys(self) -> list[str]:
        return sorted(p.stem for p in self.runs.glob("*.parquet") if not p.name.startswith("."))

    def load(self) -> pd.DataFrame:
        """Every finished run as one tidy DataFrame (temporary files ignored)."""
        frames = [pd.read_parquet(self._row_path(k)) for k in self.keys()]
        frames = [f.dropna(axis=1, how="all") for f in frames]
        if not frames:
            return pd.DataFrame()
        return pd.concat(frames, ignore_index=True, sort=False)


def _row_frame(row: dict) -> pd.DataFrame:
    flat = {}
    for k, v in row.items():
        if isinstance(v, (dict, list, tuple)):
            flat[k] = json.dumps(v, sort_keys=True, default=float)
        elif isinstance(v, np.generic):
            flat[k] = v.item()
        else:
            flat[k] = v
    frame = pd.DataFrame([flat])
    # All-None columns get an explicit dtype so every file has a concrete schema.
    for k, v in flat.items():
        if v is None:
            frame[k] = frame[k].astype("float64") if not k.endswith(("reason", "kind")) else ""
    return frame


def _clean(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, float) and np.isnan(v):
            out[k] = None
        elif isinstance(v, np.generic):
            out[k] = v.item()
        else:
            out[k] = v
    return out
