"""A store of 100 000 rows (issue 34): its load through the index against the load from the
rows, one lookup, and one study's reuse check (pytest-benchmark; recorded, never asserted).

The rows are synthetic: one real fd row (9^2, Ra = 1e3) with a new key, Ra and scene for
each, written through the store's own writer (``ResultStore.write``: checksum, atomic file,
fsync), so they are what the reader meets in a real store. ``CAVITYBENCH_BENCH_ROWS`` sets
their number (100 000 by default when timed, building them takes a few minutes; 2 000 in
the test tier). Loads run in a fresh
process each (what a report pays), from-rows and indexed interleaved, and record their wall
time and peak resident memory.

The reuse check with arrays runs on a store of its own: rows that carry the arrays of a real
fd 41^2 run, where checking a run one by one hashes each array file, and the check through
the index does not hash those the index verified.
"""

import json
import subprocess
import sys
import time

import pytest

from cavitybench.api.scene import Scene
from cavitybench.harness.execution import _reusable
from cavitybench.harness.runner import Case, run_case
from cavitybench.harness.store import ResultStore
from cavitybench.harness.store_index import INDEX_PATH

from . import size

pytestmark = pytest.mark.benchmark

ROUNDS = 3
#: Cases of the reuse check (the first ones of the store, so all reused).
REUSE = 1000

LOAD = """
import json, resource, sys, time
t0 = time.perf_counter()
import pandas as pd
from cavitybench.harness.store import ResultStore, encode_row
store = ResultStore(sys.argv[1])
if sys.argv[2] == "rows":
    frame = pd.DataFrame([encode_row(r) for r in store.records()])
else:
    frame = store.load()
print(json.dumps({"s": time.perf_counter() - t0, "rows": len(frame),
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _cases(n: int) -> list:
    return [Case("fd", Scene(ra=1e3 + k), 9, {}) for k in range(n)]


@pytest.fixture(scope="module")
def big_store(tmp_path_factory, request):
    n = size(request.config, "CAVITYBENCH_BENCH_ROWS", 100_000, 2000)
    root = tmp_path_factory.mktemp("big")
    template = ResultStore(root / "template")
    run_case(Case("fd", Scene(ra=1e3), 9, {}), template, estimate=None)
    row = template.get(template.keys()[0])
    store = ResultStore(root / "store")
    t0 = time.perf_counter()
    for case in _cases(n):
        store.write({**row, "key": case.key, "ra": case.scene.ra,
                     "scene": case.scene.key_dict(), "has_arrays": False})
    return store, n, time.perf_counter() - t0


def _load(store, how: str) -> dict:
    out = subprocess.run([sys.executable, "-c", LOAD, str(store.root), how],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_bench_store_load(benchmark, big_store):
    store, n, built = big_store
    benchmark.extra_info.update(rows=n, build_s=built)
    index = store.root / INDEX_PATH
    index.unlink(missing_ok=True)
    first = _load(store, "index")  # builds the index from the rows
    benchmark.extra_info["index_build_s"] = first["s"]
    results = {"rows": [], "index": []}

    def interleaved():
        for _ in range(ROUNDS):
            for how in ("rows", "index"):
                results[how].append(_load(store, how))

    benchmark.pedantic(interleaved, rounds=1, iterations=1)
    for how, runs in results.items():
        assert all(r["rows"] == n for r in runs)
        times = sorted(r["s"] for r in runs)
        benchmark.extra_info[f"load_{how}_s"] = times[len(times) // 2]
        benchmark.extra_info[f"load_{how}_peak_mb"] = max(r["peak_mb"] for r in runs)
    benchmark.extra_info["load_rows_over_index"] = (benchmark.extra_info["load_rows_s"]
                                                     / benchmark.extra_info["load_index_s"])
    print(benchmark.extra_info)


def test_bench_store_lookup(benchmark, big_store):
    store = big_store[0]
    key = _cases(1)[0].key
    row = benchmark(store.finished, key)
    assert row is not None and row["key"] == key


def test_bench_store_reuse_check(benchmark, big_store):
    """What a study does before it runs anything: which of its cases the store has (here
    rows without arrays, in a store of 100 000)."""
    store, n, _ = big_store
    _reuse_check(benchmark, store, _cases(min(REUSE, n)))


def _reuse_check(benchmark, store, cases) -> None:
    """The reuse check through the index against the one-by-one check it replaced
    (interleaved rounds, medians), recorded in ``extra_info``."""
    n = len(cases)
    store.load()  # the index as a study meets it: brought up to date by the last load
    times = {"one_by_one": [], "index": []}

    def one_by_one():
        return {c.key: store.finished(c.key) for c in cases}

    def through_index():
        rows, todo, _ = _reusable(cases, store, False, None, None, None)
        assert not todo
        return rows

    def interleaved():
        for _ in range(ROUNDS):
            for how, check in (("one_by_one", one_by_one), ("index", through_index)):
                t0 = time.perf_counter()
                rows = check()
                times[how].append(time.perf_counter() - t0)
                assert len(rows) == n and all(r is not None for r in rows.values())

    benchmark.pedantic(interleaved, rounds=1, iterations=1)
    assert one_by_one() == through_index()
    med = {how: sorted(t)[len(t) // 2] for how, t in times.items()}
    benchmark.extra_info.update(cases=n, one_by_one_ms_per_case=1e3 * med["one_by_one"] / n,
                                index_ms_per_case=1e3 * med["index"] / n,
                                one_by_one_over_index=med["one_by_one"] / med["index"])
    print(benchmark.extra_info)


@pytest.fixture(scope="module")
def arrays_store(tmp_path_factory, request):
    """Rows with the arrays of a real fd 41^2 run (about 100 kB each), indexed."""
    n = size(request.config, "CAVITYBENCH_BENCH_ARRAY_ROWS", REUSE, 50)
    root = tmp_path_factory.mktemp("arrays")
    template = ResultStore(root / "template")
    run_case(Case("fd", Scene(ra=1e3), 41, {}), template, estimate=None)
    key = template.keys()[0]
    row, arrays = template.get(key), template.arrays(key)
    store = ResultStore(root / "store")
    for case in _cases(n):
        store.write({**row, "key": case.key, "ra": case.scene.ra,
                     "scene": case.scene.key_dict()}, arrays)
    store.load()
    return store, n, (store.runs / f"{_cases(1)[0].key}.npz").stat().st_size


def test_bench_store_reuse_check_with_arrays(benchmark, arrays_store):
    store, n, array_bytes = arrays_store
    benchmark.extra_info["array_bytes"] = array_bytes
    _reuse_check(benchmark, store, _cases(n))
