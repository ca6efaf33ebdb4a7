"""The result store: one tidy row per run, failures included, written atomically.

Layout of a store directory::

    runs/<key>.json      one row (the commit marker of a run)
    runs/<key>.npz       the run's arrays (:mod:`cavitybench.api.arrays`)
    studies/<stem>.json  stored studies (:mod:`cavitybench.studies.base`)
    index/rows.parquet   every row in one file, for loading (:mod:`cavitybench.harness.store_index`)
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
set aside the same way, and so are:

- a row that is valid JSON but not a row (:func:`check_row`: required fields, their types,
  its key the file's);
- a row or an array file whose content does not match the checksum the row carries
  (``row_sha256`` of the row itself, ``arrays_sha256`` of its array file, both SHA-256);
- anything in ``runs/`` that is not a regular file (a symlink, a folder, a named pipe: it is
  never opened for reading, so a pipe cannot hang a command).

A row of a newer layout (its ``schema_version`` above :data:`ROW_LAYOUT_VERSION`) is no damage:
it is left in place, unused, with one warning, and never overwritten. Quarantine itself never
crashes: where a file cannot be moved, the warning says so and the run is still not used.

Keys are checked wherever the store takes one (:func:`cavitybench.base.paths.checked_key`): a
key names a file, so a crafted one must not reach outside ``runs/``.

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

import errno
import hashlib
import io
import json
import math
import os
import stat
import sys
import time
from pathlib import Path

import numpy as np

from cavitybench.base.atomic import write_bytes
from cavitybench.base.errors import InputError
from cavitybench.base.paths import KEY_PATTERN, checked_key

#: Version of the row layout, stored in every row as ``schema_version``. Not part of run
#: keys: a layout change migrates old rows on read and never invalidates a run. Layout 3
#: added the checksums; rows of layout 2 and before are read without them.
ROW_LAYOUT_VERSION = 3

#: Fields every row has, with the types they may take (None where a value may be missing).
ROW_FIELDS = {"key": (str,), "solver": (str,), "resolution": (int,), "status": (str,),
              "scene": (dict,), "options": (dict,), "schema_version": (int, type(None))}

#: Fields that hold numbers where they exist.
NUMBER_FIELDS = ("ra", "pr", "aspect", "h_eff", "wall_s", "setup_s", "warmup_s", "solve_s",
                 "peak_memory_mb", "nu_hot_mean", "nu_cold_mean", "u_max", "v_max", "nu_max",
                 "nu_min", "psi_max", "psi_mid", "steps", "unknowns", "repeat")

#: Version of what a run key hashes; bumping it would orphan every stored run.
KEY_VERSION = 1

#: Row fields stored as JSON text.
JSON_COLUMNS = ("scene", "options", "run_extra", "uncertainty", "uncertainty_kind", "limits",
                "discretisation")

#: Prefix of the flattened option columns.
OPTION_PREFIX = "option_"


def run_key(solver: str, solver_version: str, resolution: int, options: dict,
            scene_key: str, repeat: int = 0, start: str | None = None) -> str:
    """Content hash (hex, 20 characters) of what determines a run.

    ``repeat`` > 0 marks a timing repeat of the same run (its own row); 0 leaves the key as
    it always was. ``start``: the key of the run whose fields this one starts from (a
    companion's, :meth:`~cavitybench.api.solver.Solver.companion_start`); None leaves the key
    as it always was.
    """
    data = {"solver": solver, "solver_version": solver_version,
            "resolution": int(resolution), "options": options,
            "scene": json.loads(scene_key), "schema": KEY_VERSION}
    if repeat:
        data["repeat"] = int(repeat)
    if start is not None:
        data["start"] = str(start)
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
            flat[OPTION_PREFIX + name] = plain(value)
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


class DamagedRow(ValueError):
    """A row file that is no valid row: it is set aside."""


class NewerRow(Exception):
    """A row written by a newer cavitybench: left in place and unused."""


def check_row(flat: dict, key: str) -> None:
    """DamagedRow unless ``flat`` (a row file's object) has every field of
    :data:`ROW_FIELDS` with its type, numbers where :data:`NUMBER_FIELDS` has values, the
    key of its file, and a layout this code reads; NewerRow for a newer layout."""
    if not isinstance(flat, dict):
        raise DamagedRow("not a JSON object")
    version = flat.get("schema_version")
    if isinstance(version, int) and not isinstance(version, bool) \
            and version > ROW_LAYOUT_VERSION:
        raise NewerRow(version)
    for name, kinds in ROW_FIELDS.items():
        value = flat.get(name)
        if name in ("scene", "options") and isinstance(value, str):  # stored as JSON text
            try:
                value = json.loads(value)
            except ValueError:
                raise DamagedRow(f"field {name} is not JSON") from None
        if isinstance(value, bool) or not isinstance(value, kinds):
            raise DamagedRow(f"field {name} is {type(value).__name__}, not "
                             f"{' or '.join(k.__name__ for k in kinds)}")
    if flat["key"] != key:
        raise DamagedRow(f"its key {flat['key']!r} is not its file's")
    for name in JSON_COLUMNS:  # JSON text, or nothing
        value = flat.get(name)
        if value is None or (name in ("scene", "options") and isinstance(value, dict)):
            continue
        try:
            if not isinstance(value, str):
                raise TypeError(type(value).__name__)
            json.loads(value)
        except (TypeError, ValueError):
            raise DamagedRow(f"field {name} is no JSON text") from None
    for name in NUMBER_FIELDS:
        value = flat.get(name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise DamagedRow(f"field {name} is {type(value).__name__}, not a number")


def row_checksum(flat: dict) -> str:
    """SHA-256 of a row file's object without its own checksum (canonical JSON)."""
    body = {k: v for k, v in flat.items() if k != "row_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, allow_nan=False).encode()).hexdigest()


def _read_regular(path: Path) -> bytes:
    """The bytes of ``path``, refusing anything but a regular file: the file is opened
    without following a symlink and without blocking (a named pipe opens at once), and
    checked before it is read. FileNotFoundError where there is nothing."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError as exc:
        if exc.errno == errno.ELOOP:  # O_NOFOLLOW on a symlink
            raise DamagedRow("a symlink, not a regular file") from None
        raise
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise DamagedRow("not a regular file")
        with os.fdopen(fd, "rb", closefd=False) as fh:
            return fh.read()
    finally:
        os.close(fd)


class ResultStore:
    """A directory of run rows. ``ResultStore(path)`` creates it if needed."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.runs = self.root / "runs"
        try:
            self.runs.mkdir(parents=True, exist_ok=True)
        except (FileExistsError, NotADirectoryError):
            raise InputError("--store", str(self.root), "a store folder whose runs/ is a "
                             "folder (runs/ is a file here)") from None
        if not self.runs.is_dir() or self.runs.is_symlink():
            raise InputError("--store", str(self.root), "a store folder whose runs/ is a "
                             "folder of its own, not a link")
        self._newer_warned = False

    def _row_path(self, key: str) -> Path:
        return self.runs / f"{checked_key(key)}.json"

    def _legacy_row_path(self, key: str) -> Path:
        return self.runs / f"{checked_key(key)}.parquet"

    def _arrays_path(self, key: str) -> Path:
        return self.runs / f"{checked_key(key)}.npz"

    def has(self, key: str) -> bool:
        return os.path.lexists(self._row_path(key)) or \
            os.path.lexists(self._legacy_row_path(key))

    def write(self, row: dict, arrays: dict | None = None) -> dict:
        """Store a run: its arrays first, then the row (the row marks the run as finished),
        each with its checksum in the row. Returns the row as :meth:`get` reads it back. A
        stored row of a newer layout is kept."""
        key = checked_key(row["key"])
        row = {"has_arrays": bool(arrays), **row}
        if self._newer(key):
            return normalise_row(row)
        if arrays:
            buf = io.BytesIO()
            np.savez_compressed(buf, **{k: np.asarray(v) for k, v in arrays.items()})
            data = buf.getvalue()
            write_bytes(self._arrays_path(key), data)
            row["arrays_sha256"] = hashlib.sha256(data).hexdigest()
        flat = encode_row(row)
        check_row(flat, key)  # what would be set aside on reading is never written
        flat["row_sha256"] = row_checksum(flat)
        text = json.dumps(flat, sort_keys=True, allow_nan=False)
        write_bytes(self._row_path(key), text.encode())
        return decode_row({k: v for k, v in flat.items() if k != "row_sha256"})

    def _newer(self, key: str) -> bool:
        """Whether the stored row of ``key`` is of a newer layout (one warning per store)."""
        try:
            flat = json.loads(_read_regular(self._row_path(key)))
            check_row(flat, key)
        except NewerRow as exc:
            self._warn_newer(exc.args[0])
            return True
        except Exception:  # nothing there, or damage: get() deals with it
            return False
        return False

    def _warn_newer(self, version) -> None:
        if not self._newer_warned:
            self._newer_warned = True
            print(f"warning: store {self.root}: rows of layout {version} are from a newer "
                  f"cavitybench (this one reads {ROW_LAYOUT_VERSION} and before); they are "
                  "left in place and not used", file=sys.stderr)

    def _read_flat(self, key: str) -> dict:
        path = self._row_path(key)
        if os.path.lexists(path):
            flat = json.loads(_read_regular(path))
            check_row(flat, key)
            stored = flat.pop("row_sha256", None)
            if stored is not None and stored != row_checksum(flat):
                raise DamagedRow("its content does not match its checksum")
            return flat
        # stores written before rows were JSON (Parquet through pandas/pyarrow)
        import pyarrow.parquet as pq  # pyarrow: only for stores written before rows were JSON

        _read_regular(self._legacy_row_path(key))  # refuses anything but a regular file
        flat = pq.read_table(self._legacy_row_path(key)).to_pylist()[0]
        check_row(flat, key)
        flat.pop("row_sha256", None)  # Parquet rows predate the checksums
        return flat

    def quarantine(self, key: str, why: str) -> None:
        """Move the files of run ``key`` to ``quarantine/`` (one warning line): the run is
        recomputed when a study needs it again. Never raises: where a file cannot be moved,
        the warning says so."""
        folder = self.root / "quarantine"
        stamp = time.strftime("%Y%m%dT%H%M%S")
        left = []
        for path in (self._row_path(key), self._legacy_row_path(key), self._arrays_path(key)):
            if not os.path.lexists(path):
                continue
            try:
                folder.mkdir(exist_ok=True)
                os.replace(path, folder / f"{path.name}.{stamp}")
            except OSError as exc:
                left.append(f"{path.name}: {exc.strerror or type(exc).__name__}")
        where = "set aside in quarantine/" if not left else \
            f"not used, and could not be set aside ({'; '.join(left)})"
        print(f"warning: store {self.root}: run {key} {where} ({why}); it will be recomputed",
              file=sys.stderr)

    def get(self, key: str) -> dict | None:
        """The decoded row of ``key``, or None (also for a damaged row, which is set aside,
        and for a row of a newer layout, which is left in place)."""
        if not self.has(key):
            return None
        try:
            row = decode_row(self._read_flat(key))
        except NewerRow as exc:
            self._warn_newer(exc.args[0])
            return None
        except FileNotFoundError:  # removed since has(): another process healed it
            return None
        except Exception as exc:  # any unreadable file: pyarrow, OSError, JSON, bad shape
            detail = f": {exc}" if isinstance(exc, DamagedRow) else ""
            self.quarantine(key, f"unreadable row: {type(exc).__name__}{detail}")
            return None
        if row.get("has_arrays") and not os.path.lexists(self._arrays_path(key)):
            self.quarantine(key, "its array file is missing")
            return None
        return row

    def records(self, keys=None) -> list[dict]:
        """Decoded rows: of ``keys`` (in their order, missing ones left out), or of every run."""
        keys = self.keys() if keys is None else list(dict.fromkeys(keys))
        return [row for row in map(self.get, keys) if row is not None]

    def finished(self, key: str) -> dict | None:
        """The row of a run that is stored whole (its row readable, its array file intact
        against its checksum), or None: what a study reuses instead of running the case
        again."""
        row = self.get(key)
        if row is None or not row.get("has_arrays"):
            return row
        return row if self._verified_arrays(key, row) is not None else None

    def finished_rows(self, keys) -> dict[str, dict]:
        """{key: row} of those of ``keys`` stored whole: :meth:`finished` of each, found
        through the store's index (:func:`cavitybench.harness.store_index.finished`), so
        that a study's reuse check does not hash again the arrays the index verified."""
        from cavitybench.harness.store_index import finished

        return finished(self, keys)

    def _verified_arrays(self, key: str, row: dict) -> bytes | None:
        """The array file's bytes, checked against the row's checksum and opened as an
        archive; None (the run set aside) for damage."""
        try:
            data = _read_regular(self._arrays_path(key))
            want = row.get("arrays_sha256")
            if want is not None and hashlib.sha256(data).hexdigest() != want:
                raise DamagedRow("its content does not match its checksum")
            with np.load(io.BytesIO(data)) as archive:
                archive.files  # reads the zip directory: a truncated file fails here
        except FileNotFoundError:
            self.quarantine(key, "its array file is missing")
            return None
        except Exception as exc:
            detail = f": {exc}" if isinstance(exc, DamagedRow) else ""
            self.quarantine(key, f"unreadable arrays: {type(exc).__name__}{detail}")
            return None
        return data

    def arrays(self, key: str) -> dict[str, np.ndarray]:
        """The run's stored arrays ({} where it has none; a damaged file is set aside with
        its row, and {} returned)."""
        if not os.path.lexists(self._arrays_path(key)):
            return {}
        row = self.get(key)
        data = None if row is None else self._verified_arrays(key, row)
        if data is None:
            return {}
        try:
            with np.load(io.BytesIO(data)) as archive:
                return {k: archive[k] for k in archive.files}
        except Exception as exc:  # damage inside a member (a row without a checksum)
            self.quarantine(key, f"unreadable arrays: {type(exc).__name__}")
            return {}

    def keys(self) -> list[str]:
        """The keys of the stored runs: row files named by a key (temporary files and
        anything else left alone)."""
        return sorted({p.stem for pattern in ("*.json", "*.parquet")
                       for p in self.runs.glob(pattern) if KEY_PATTERN.fullmatch(p.stem)})

    def load(self):
        """Every finished run as one tidy DataFrame: one row per run (sorted by key), options
        as ``option_<name>`` columns, JSON columns as text (temporary files ignored), read
        through the store's index (:mod:`cavitybench.harness.store_index`)."""
        from cavitybench.harness.store_index import load_frame

        return load_frame(self)

    def indexed_rows(self, keys, columns) -> list[dict]:
        """Those of ``columns`` the index has, of the finished rows of ``keys``, through
        :meth:`load`: a report over thousands of runs does not read one file each. JSON
        columns stay text; a missing value is None."""
        from cavitybench.base.formatting import missing

        frame = self.load()
        if not len(frame):
            return []
        frame = frame[frame["key"].isin(set(keys))]
        names = [c for c in columns if c in frame.columns]
        return [{c: None if missing(v) else v for c, v in zip(names, values)}
                for values in zip(*(frame[c].tolist() for c in names))]
