"""The store's index (issue 34, :mod:`cavitybench.harness.store_index`): a load through it is
the load from the rows, it follows every change of the rows, and a damaged index is set aside
and rebuilt."""

import os

import pandas as pd
import pytest

from cavitybench.api.scene import Scene
from cavitybench.harness import store_index
from cavitybench.harness.runner import Case, run_case
from cavitybench.harness.store import ResultStore, encode_row


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    """Three real rows (fd, tiny), run once for the module."""
    store = ResultStore(tmp_path_factory.mktemp("template"))
    for ra in (1e3, 2e3, 3e3):
        run_case(Case("fd", Scene(ra=ra), 9, {}), store, estimate=None)
    return store


def _copy(template, tmp_path) -> ResultStore:
    store = ResultStore(tmp_path / "s")
    for key in template.keys():
        for ext in ("json", "npz"):
            src = template.runs / f"{key}.{ext}"
            if src.exists():
                (store.runs / src.name).write_bytes(src.read_bytes())
    return store


def _from_rows(store) -> pd.DataFrame:
    """The load as it was before the index: every row read from its file."""
    return pd.DataFrame([encode_row(r) for r in store.records()])


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    a = a[sorted(a.columns)].reset_index(drop=True)
    b = b[sorted(b.columns)].reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b, check_dtype=False)


def _count_reads(store, monkeypatch) -> list:
    reads = []
    real = type(store).get

    def get(self, key):
        reads.append(key)
        return real(self, key)

    monkeypatch.setattr(type(store), "get", get)
    return reads


def test_load_through_the_index_is_the_load_from_the_rows(template, tmp_path, monkeypatch):
    store = _copy(template, tmp_path)
    want = _from_rows(store)
    _same(store.load(), want)  # builds the index
    assert (store.root / store_index.INDEX_PATH).is_file()
    reads = _count_reads(store, monkeypatch)
    _same(store.load(), want)
    assert reads == []  # the second load reads no row file


def test_the_index_follows_new_rewritten_and_removed_rows(template, tmp_path, monkeypatch):
    store = _copy(template, tmp_path)
    store.load()
    keys = store.keys()
    row = store.get(keys[0])
    store.write({**row, "reason": "rewritten"}, store.arrays(keys[0]))  # same key, new file
    os.unlink(store.runs / f"{keys[1]}.json")
    os.unlink(store.runs / f"{keys[1]}.npz")
    fresh = ResultStore(tmp_path / "other")
    run_case(Case("fd", Scene(ra=4e3), 9, {}), fresh, estimate=None)
    new = fresh.keys()[0]
    for ext in ("json", "npz"):
        (store.runs / f"{new}.{ext}").write_bytes((fresh.runs / f"{new}.{ext}").read_bytes())
    reads = _count_reads(store, monkeypatch)
    frame = store.load()
    assert sorted(reads) == sorted([keys[0], new])  # only what changed is read
    assert sorted(frame["key"]) == sorted([keys[0], keys[2], new])
    assert frame.set_index("key").loc[keys[0], "reason"] == "rewritten"
    _same(frame, _from_rows(store))


def test_an_indexed_row_whose_arrays_vanished_is_set_aside(template, tmp_path, capsys):
    store = _copy(template, tmp_path)
    store.load()
    key = store.keys()[0]
    os.unlink(store.runs / f"{key}.npz")
    frame = store.load()
    assert key not in set(frame["key"])
    assert "its array file is missing" in capsys.readouterr().err
    assert list((store.root / "quarantine").glob(f"{key}.json.*"))


@pytest.mark.parametrize("damage", [b"", b"garbage, not Parquet", "truncated", "layout"])
def test_a_damaged_index_is_set_aside_and_rebuilt(template, tmp_path, capsys, damage):
    store = _copy(template, tmp_path)
    want = _from_rows(store)
    store.load()
    path = store.root / store_index.INDEX_PATH
    if damage == "truncated":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "layout":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        pq.write_table(table.replace_schema_metadata(
            {b"cavitybench_index_layout": b"999"}), path)
    else:
        path.write_bytes(damage)
    capsys.readouterr()
    _same(store.load(), want)
    err = capsys.readouterr().err
    assert err.count("warning") == 1 and "index" in err, err
    assert list((store.root / "quarantine").glob("rows.parquet.*"))
    _same(store.load(), want)
    assert capsys.readouterr().err == ""  # rebuilt: the next load is quiet


def test_a_column_of_mixed_types_round_trips(tmp_path):
    """A column pyarrow cannot type (here a number in one row, text in another) is kept as
    JSON text in the index and read back as it was."""
    frame = pd.DataFrame({"key": ["a" * 20, "b" * 20], "odd": [1.5, "text"],
                          **{c: [1, 2] for c in store_index.INDEX_COLUMNS}})
    path = tmp_path / "rows.parquet"
    store_index._write(path, frame)
    back, why = store_index._read(path)
    assert why is None
    assert back["odd"].tolist() == [1.5, "text"]


def test_an_empty_store_loads_empty(tmp_path, capsys):
    store = ResultStore(tmp_path / "s")
    assert store.load().empty
    assert store.load().empty  # from the index written by the first: not damage
    assert "warning" not in capsys.readouterr().err
    assert not (tmp_path / "s" / "quarantine").exists()


def _count_hashes(store, monkeypatch) -> list:
    """The keys whose array files are hashed against their rows' checksums."""
    hashed = []
    real = type(store)._verified_arrays

    def verified(self, key, row):
        hashed.append(key)
        return real(self, key, row)

    monkeypatch.setattr(type(store), "_verified_arrays", verified)
    return hashed


def test_a_reuse_check_through_the_index_hashes_no_verified_arrays(template, tmp_path,
                                                                   monkeypatch):
    store = _copy(template, tmp_path)
    keys = store.keys()
    want = {k: store.finished(k) for k in keys}
    store.load()  # indexes the rows, their arrays verified once
    fresh = ResultStore(tmp_path / "other")
    run_case(Case("fd", Scene(ra=4e3), 9, {}), fresh, estimate=None)
    new = fresh.keys()[0]
    for ext in ("json", "npz"):  # written after the load: not in the index
        (store.runs / f"{new}.{ext}").write_bytes((fresh.runs / f"{new}.{ext}").read_bytes())
    want[new] = fresh.finished(new)
    hashed = _count_hashes(store, monkeypatch)
    got = store.finished_rows([*keys, new, "0" * 20])
    assert got == want  # the same rows as one by one; an unknown key is left out
    assert hashed == [new]  # only the row the index does not know is checked in full


@pytest.mark.parametrize("change", ["garbage", "other arrays", "index gone"])
def test_arrays_changed_since_the_index_are_checked_again(template, tmp_path, capsys, change):
    store = _copy(template, tmp_path)
    keys = store.keys()
    store.load()
    victim = store.runs / f"{keys[0]}.npz"
    if change == "garbage":
        victim.write_bytes(b"not an archive")
    elif change == "other arrays":  # a whole archive, but not the one its row names
        victim.write_bytes((store.runs / f"{keys[1]}.npz").read_bytes())
    else:
        victim.write_bytes(victim.read_bytes()[:-10])
        os.unlink(store.root / store_index.INDEX_PATH)
    got = store.finished_rows(keys)
    assert sorted(got) == sorted(keys[1:])
    assert "unreadable arrays" in capsys.readouterr().err
    assert list((store.root / "quarantine").glob(f"{keys[0]}.npz.*"))


def test_an_index_of_an_earlier_layout_is_rebuilt_quietly(template, tmp_path, capsys):
    """An index an earlier cavitybench wrote is no damage: it is rebuilt without a warning
    and nothing goes to quarantine/."""
    import pyarrow.parquet as pq

    store = _copy(template, tmp_path)
    want = _from_rows(store)
    store.load()
    path = store.root / store_index.INDEX_PATH
    table = pq.read_table(path)
    pq.write_table(table.replace_schema_metadata(
        {**table.schema.metadata, b"cavitybench_index_layout": b"1"}), path)
    capsys.readouterr()
    _same(store.load(), want)
    assert capsys.readouterr().err == ""
    assert not (store.root / "quarantine").exists()
    assert pq.read_schema(path).metadata[b"cavitybench_index_layout"] == (
        str(store_index.INDEX_LAYOUT).encode())
