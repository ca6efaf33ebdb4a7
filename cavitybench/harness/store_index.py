"""The store's index: every row of a store in one Parquet file, so that
:meth:`cavitybench.harness.store.ResultStore.load` reads 100 000 rows in about a second
instead of opening 100 000 JSON files (issue 34).

Rows stay the truth; the index is a cache of them at ``index/rows.parquet``, each row with the
signature of the file it was read from (inode, modification time in ns, size) and that of its
array file when that was checked against the row's checksum. A load lists ``runs/`` with
those signatures, takes from the index every row whose files are unchanged (the atomic writer
replaces a file, so a rewritten one has a new inode), and reads the others through
:meth:`~cavitybench.harness.store.ResultStore.finished`, which checks the row and its arrays
and sets damage aside. When that delta is more than :data:`REWRITE_FRACTION` of the rows, or
the index was missing, damaged or of another layout, the load writes the index again,
atomically: a study that loads a store twice reads it from the index the second time.

Studies find the runs they can reuse through the index (:func:`finished`): a row whose files
have the signatures the index verified them with is read without hashing its arrays again,
which is most of the cost of a reuse check. A file changed in place with its size and
modification time kept is not seen there; it is when its arrays are read, which checks
their checksum every time.

Writers never touch the index: a run's child writes only its row and its arrays, with no
shared file to lock between processes or machines on one store (a Parquet file cannot take
one row at a time anyway). The first load after them folds their rows in.

Why Parquet, not SQLite: the load is a DataFrame of about a hundred columns, most of them
numbers, and a columnar file becomes one in a few array copies (pyarrow, already a
dependency), where SQLite hands out one Python object per cell (about 4 s for 100 000 rows
here). SQLite's locking, the other reason to choose it, is not needed by a file that only
readers rewrite atomically, and is unreliable on the network file systems a cluster shares
a store on.

A damaged index (unreadable, or of no layout this cavitybench knows) is named in one warning,
moved to ``quarantine/`` and rebuilt from the rows; one of an earlier layout is rebuilt
quietly, as a missing one is.
"""

from __future__ import annotations

import io
import json
import os
import sys
import time
from pathlib import Path

from cavitybench.base.atomic import write_bytes
from cavitybench.base.paths import KEY_PATTERN

#: Layout of the index file (in its Parquet metadata); another one is rebuilt. Layout 2
#: added the array files' signatures.
INDEX_LAYOUT = 2

#: Where the index lives inside a store.
INDEX_PATH = Path("index") / "rows.parquet"

#: The columns of a row's file signature (dropped from what a load returns).
SIGNATURE = ("_index_ino", "_index_mtime_ns", "_index_size")

#: The columns of the signature the array file had when it was checked against the row's
#: checksum; NO_ARRAYS for a row without one. Integers, never null: a null would make the
#: column float and round the nanoseconds.
ARRAYS_SIGNATURE = ("_index_arrays_ino", "_index_arrays_mtime_ns", "_index_arrays_size")
NO_ARRAYS = (-1, -1, -1)

#: Every column the index adds to a row.
INDEX_COLUMNS = SIGNATURE + ARRAYS_SIGNATURE

#: The index is written again when more than this fraction of the rows had to be read from
#: their files (at least one row).
REWRITE_FRACTION = 0.01

#: The files of a run in ``runs/``: its row (JSON, or Parquet in old stores) and its arrays.
ROW_EXTENSIONS = frozenset(("json", "parquet", "npz"))

#: The metadata key of the columns stored as JSON text (a column of mixed types).
JSON_COLUMNS = b"cavitybench_json_columns"


def scan(runs: Path) -> tuple[dict, dict]:
    """({key: signature} of the row files in ``runs``, {key: signature} of the array files)."""
    rows, arrays = {}, {}
    match = KEY_PATTERN.fullmatch
    with os.scandir(runs) as entries:
        for entry in entries:
            stem, _, ext = entry.name.rpartition(".")
            if ext not in ROW_EXTENSIONS or not match(stem):
                continue
            try:
                st = entry.stat(follow_symlinks=False)
            except OSError:
                continue
            (arrays if ext == "npz" else rows)[stem] = _signature_of(st)
    return rows, arrays


def signature(path) -> tuple | None:
    """The signature of the file at ``path`` (None when it is not there)."""
    try:
        return _signature_of(os.stat(path, follow_symlinks=False))
    except OSError:
        return None


def _signature_of(st: os.stat_result) -> tuple:
    return (st.st_ino, st.st_mtime_ns, st.st_size)


def load_frame(store):
    """Every finished run of ``store`` as one tidy DataFrame (rows sorted by key), through the
    index, which is brought up to date."""
    import pandas as pd  # pandas: only for a DataFrame

    from cavitybench.harness.store import encode_row

    path = store.root / INDEX_PATH
    signatures, arrays = scan(store.runs)
    indexed, damage = _read(path)
    if damage:
        _set_aside(store, path, damage)
    fresh = _fresh(indexed, signatures, arrays)
    fresh_keys = set() if fresh is None else set(fresh["key"].tolist())
    todo = sorted(k for k in signatures if k not in fresh_keys)
    read = []
    for key in todo:
        row = store.finished(key)  # its arrays checked against the row's checksum, once
        if row is not None:
            verified = arrays.get(key, NO_ARRAYS) if row.get("has_arrays") else NO_ARRAYS
            read.append({**encode_row(row), **dict(zip(SIGNATURE, signatures[key])),
                         **dict(zip(ARRAYS_SIGNATURE, verified))})
    parts = [p for p in (fresh, pd.DataFrame(read) if read else None)
             if p is not None and len(p)]
    frame = pd.concat(parts, ignore_index=True) if len(parts) > 1 else (
        parts[0].reset_index(drop=True) if parts else pd.DataFrame())
    if len(frame):
        frame = frame.sort_values("key", kind="stable", ignore_index=True)
    dropped = 0 if indexed is None else len(indexed) - len(fresh)
    changed = len(todo) + dropped
    if indexed is None or changed > max(REWRITE_FRACTION * len(frame), 0):
        _write(path, frame)
    return frame.drop(columns=[c for c in INDEX_COLUMNS if c in frame.columns])


def _fresh(indexed, signatures: dict, arrays: dict):
    """The rows of the index whose row file is still the one they were read from, and whose
    array file, if they have one, is still the one that was verified."""
    if indexed is None or not len(indexed):
        return indexed
    keys = indexed["key"].tolist()
    rows = zip(*(indexed[c].to_numpy().tolist() for c in SIGNATURE))
    verified = zip(*(indexed[c].to_numpy().tolist() for c in ARRAYS_SIGNATURE))
    same = [signatures.get(k) == tuple(r) and (tuple(a) == NO_ARRAYS or arrays.get(k) == tuple(a))
            for k, r, a in zip(keys, rows, verified)]
    return indexed[same]


def finished(store, keys) -> dict:
    """{key: row} of those of ``keys`` that ``store`` holds whole, found through the index:
    what :meth:`~cavitybench.harness.store.ResultStore.finished` gives for each, but a row
    whose files are the ones the index verified is read without hashing its arrays again.
    Rows the index does not know (written since the last load) or whose files changed are
    checked in full, and damage is set aside as there."""
    wanted = list(dict.fromkeys(keys))
    known = _verified(store.root / INDEX_PATH, wanted)
    out = {}
    for key in wanted:
        row = None
        entry = known.get(key)
        if entry is not None and signature(store._row_path(key)) == entry[0]:
            row = store.get(key)
            if row is None:  # set aside, or gone since
                continue
            if row.get("has_arrays") and not (
                    entry[1] != NO_ARRAYS and row.get("arrays_sha256") == entry[2]
                    and signature(store._arrays_path(key)) == entry[1]):
                row = None
        if row is None:
            row = store.finished(key)
        if row is not None:
            out[key] = row
    return out


def _verified(path: Path, keys: list) -> dict:
    """{key: (row signature, arrays signature, arrays checksum)} of those of ``keys`` the
    index at ``path`` holds; {} when it is missing, unreadable or of another layout (the next
    load deals with it)."""
    try:
        import pyarrow as pa  # pyarrow: only for the index
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        schema = pq.read_schema(path)
        if int((schema.metadata or {}).get(b"cavitybench_index_layout", b"0")) != INDEX_LAYOUT:
            return {}
        columns = ["key", *INDEX_COLUMNS] + (["arrays_sha256"] if "arrays_sha256" in
                                              schema.names else [])
        table = pq.read_table(path, columns=columns)
        table = table.filter(pc.is_in(table["key"], value_set=pa.array(keys, pa.string())))
        data = table.to_pydict()
    except Exception:  # missing or damaged: every key is checked in full
        return {}
    checksums = data.get("arrays_sha256", [None] * len(data["key"]))
    return {k: (tuple(data[c][i] for c in SIGNATURE),
                tuple(data[c][i] for c in ARRAYS_SIGNATURE), checksums[i])
            for i, k in enumerate(data["key"])}


def _read(path: Path):
    """(the index as a DataFrame, None) or (None, why it is not usable: None when missing)."""
    if not os.path.lexists(path):
        return None, None
    try:
        import pyarrow.parquet as pq  # pyarrow: only for the index

        table = pq.read_table(path)
        meta = table.schema.metadata or {}
        layout = int(meta.get(b"cavitybench_index_layout", b"0"))
        if 1 <= layout < INDEX_LAYOUT:  # an earlier cavitybench's: rebuilt, nothing damaged
            return None, None
        if layout != INDEX_LAYOUT:
            return None, f"index layout {layout}, this cavitybench writes {INDEX_LAYOUT}"
        frame = table.to_pandas()
        missing = [c for c in ("key", *INDEX_COLUMNS) if c not in frame.columns]
        if missing:
            return None, f"index without its columns {missing}"
        for column in json.loads(meta.get(JSON_COLUMNS, b"[]")):
            frame[column] = [None if v is None else json.loads(v) for v in frame[column]]
        return frame, None
    except Exception as exc:  # any unreadable file: truncated, garbage, not Parquet
        return None, f"unreadable index: {type(exc).__name__}"


def _set_aside(store, path: Path, why: str) -> None:
    """Move a damaged index to ``quarantine/`` (one warning); it is rebuilt from the rows."""
    folder = store.root / "quarantine"
    try:
        folder.mkdir(exist_ok=True)
        os.replace(path, folder / f"{path.name}.{time.strftime('%Y%m%dT%H%M%S')}")
        where = "set aside in quarantine/"
    except OSError as exc:
        where = f"not used ({exc.strerror or type(exc).__name__})"
    print(f"warning: store {store.root}: its index {where} ({why}); rebuilt from the rows",
          file=sys.stderr)


def _write(path: Path, frame) -> None:
    """Write the index atomically; a column pyarrow cannot type (mixed types) goes as JSON
    text. A store that cannot take it (read-only) is read from its rows next time."""
    import pyarrow as pa  # pyarrow: only for the index
    import pyarrow.parquet as pq

    columns, as_json = {}, []
    for name in frame.columns:
        values = frame[name].tolist()
        try:
            columns[name] = pa.array(values, from_pandas=True)
        except (pa.ArrowInvalid, pa.ArrowTypeError, OverflowError):
            columns[name] = pa.array([None if _missing(v) else json.dumps(v) for v in values],
                                     type=pa.string())
            as_json.append(name)
    if not columns:  # no rows: the columns a read checks for, empty
        columns = {"key": pa.array([], pa.string()),
                   **{c: pa.array([], pa.int64()) for c in INDEX_COLUMNS}}
    table = pa.table(columns)
    table = table.replace_schema_metadata({b"cavitybench_index_layout": str(INDEX_LAYOUT),
                                           JSON_COLUMNS: json.dumps(as_json)})
    buf = io.BytesIO()
    pq.write_table(table, buf)
    try:
        write_bytes(path, buf.getvalue())
    except OSError:
        pass


def _missing(value) -> bool:
    return value is None or (isinstance(value, float) and value != value)
