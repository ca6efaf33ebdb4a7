"""The store's index: every row of a store in one Parquet file, so that
:meth:`cavitybench.harness.store.ResultStore.load` reads 100 000 rows in about a second
instead of opening 100 000 JSON files (issue 34).

Rows stay the truth; the index is a cache of them at ``index/rows.parquet``, each row with the
signature of the file it was read from (inode, modification time in ns, size). A load lists
``runs/`` with those signatures, takes from the index every row whose file is unchanged (the
atomic writer replaces a file, so a rewritten row has a new inode), and reads the others
through :meth:`~cavitybench.harness.store.ResultStore.get`, which checks them and sets damage
aside. A row whose array file has vanished is read again too, so that it is set aside as
before. When that delta is more than :data:`REWRITE_FRACTION` of the rows, or the index was
missing, damaged or of another layout, the load writes the index again, atomically: a study
that loads a store twice reads it from the index the second time.

Writers never touch the index: a run's child writes only its row and its arrays, with no
shared file to lock between processes or machines on one store (a Parquet file cannot take
one row at a time anyway). The first load after them folds their rows in.

Why Parquet, not SQLite: the load is a DataFrame of about a hundred columns, most of them
numbers, and a columnar file becomes one in a few array copies (pyarrow, already a
dependency), where SQLite hands out one Python object per cell (about 4 s for 100 000 rows
here). SQLite's locking, the other reason to choose it, is not needed by a file that only
readers rewrite atomically, and is unreliable on the network file systems a cluster shares
a store on.

A damaged index (unreadable, or not of this layout) is named in one warning, moved to
``quarantine/`` and rebuilt from the rows.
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

#: Layout of the index file (in its Parquet metadata); another one is rebuilt.
INDEX_LAYOUT = 1

#: Where the index lives inside a store.
INDEX_PATH = Path("index") / "rows.parquet"

#: The columns of a row's file signature (dropped from what a load returns).
SIGNATURE = ("_index_ino", "_index_mtime_ns", "_index_size")

#: The index is written again when more than this fraction of the rows had to be read from
#: their files (at least one row).
REWRITE_FRACTION = 0.01

#: The files of a run in ``runs/``: its row (JSON, or Parquet in old stores) and its arrays.
ROW_EXTENSIONS = frozenset(("json", "parquet", "npz"))

#: The metadata key of the columns stored as JSON text (a column of mixed types).
JSON_COLUMNS = b"cavitybench_json_columns"


def scan(runs: Path) -> tuple[dict, set]:
    """({key: signature} of the row files in ``runs``, {keys with an array file})."""
    rows, arrays = {}, set()
    match = KEY_PATTERN.fullmatch
    with os.scandir(runs) as entries:
        for entry in entries:
            stem, _, ext = entry.name.rpartition(".")
            if ext not in ROW_EXTENSIONS or not match(stem):
                continue
            if ext == "npz":
                arrays.add(stem)
            else:
                try:
                    st = entry.stat(follow_symlinks=False)
                except OSError:
                    continue
                rows[stem] = (st.st_ino, st.st_mtime_ns, st.st_size)
    return rows, arrays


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
        row = store.get(key)
        if row is not None:
            read.append({**encode_row(row), **dict(zip(SIGNATURE, signatures[key]))})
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
    return frame.drop(columns=[c for c in SIGNATURE if c in frame.columns])


def _fresh(indexed, signatures: dict, arrays: set):
    """The rows of the index whose file is still the one they were read from (and whose
    array file, if they have one, is still there)."""
    if indexed is None or not len(indexed):
        return indexed
    keys = indexed["key"].tolist()
    stored = zip(*(indexed[c].to_numpy().tolist() for c in SIGNATURE))
    same = [signatures.get(k) == s for k, s in zip(keys, stored)]
    if "has_arrays" in indexed.columns:
        wants = indexed["has_arrays"].tolist()
        same = [ok and not (w is True and k not in arrays)
                for ok, w, k in zip(same, wants, keys)]
    return indexed[same]


def _read(path: Path):
    """(the index as a DataFrame, None) or (None, why it is not usable: None when missing)."""
    if not os.path.lexists(path):
        return None, None
    try:
        import pyarrow.parquet as pq  # pyarrow: only for the index

        table = pq.read_table(path)
        meta = table.schema.metadata or {}
        layout = int(meta.get(b"cavitybench_index_layout", b"0"))
        if layout != INDEX_LAYOUT:
            return None, f"index layout {layout}, this cavitybench writes {INDEX_LAYOUT}"
        frame = table.to_pandas()
        missing = [c for c in ("key", *SIGNATURE) if c not in frame.columns]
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
                   **{c: pa.array([], pa.int64()) for c in SIGNATURE}}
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
