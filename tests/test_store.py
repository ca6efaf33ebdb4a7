"""The store: reuse, atomic rows under SIGKILL, concurrent writers."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

from cavitybench.harness.store import ResultStore, run_key


def _key(name: str) -> str:
    """A valid run key (20 lowercase hex digits) for a short test name."""
    import hashlib

    return hashlib.sha256(name.encode()).hexdigest()[:20]


def _row(key, value=1.0):
    key = key if len(key) == 20 else _key(key)
    return {"key": key, "resolution": 8, "scene": {"ra": 1e3}, "solver": "x", "status": "converged", "nu_hot_mean": value,
            "reason": "", "options": {"a": 1}, "missing": None}


def test_write_read_roundtrip(tmp_path):
    st = ResultStore(tmp_path)
    st.write(_row("k1", 2.5), {"a": [1, 2, 3]})
    assert st.has(_key("k1")) and not st.has(_key("k2"))
    row = st.get(_key("k1"))
    assert row["nu_hot_mean"] == 2.5 and row["missing"] is None
    assert list(st.arrays(_key("k1"))["a"]) == [1, 2, 3]
    assert len(st.load()) == 1


def test_key_is_content_hash():
    a = run_key("fd", "1", 41, {"x": 1}, '{"ra": 1000.0}')
    assert a == run_key("fd", "1", 41, {"x": 1}, '{"ra": 1000.0}')
    assert a != run_key("fd", "1", 41, {"x": 2}, '{"ra": 1000.0}')
    assert a != run_key("fd", "2", 41, {"x": 1}, '{"ra": 1000.0}')



def test_option_added_later_keeps_earlier_keys_at_its_default():
    """An option with ``added_in`` is left out of the key at its default (the stored runs from
    before it stay valid); any other value, or an ordinary option, changes the key."""
    from cavitybench.api.scene import Scene
    from cavitybench.api.solver import OptionSpec
    from cavitybench.harness.runner import Case
    from cavitybench.plugins import registry
    from cavitybench_solvers.fd import FiniteDifferenceSolver as FD

    class Later(FD):
        options = FD.options + (OptionSpec("new_term", 0.0, "a later addition", added_in="2"),)

    class Ordinary(FD):
        options = FD.options + (OptionSpec("new_term", 0.0, "an ordinary option"),)

    before = FD.resolve_options({})
    assert Later.key_options(Later.resolve_options({})) == before
    assert Later.key_options(Later.resolve_options({"new_term": 0.5}))["new_term"] == 0.5
    assert "new_term" in Ordinary.key_options(Ordinary.resolve_options({}))
    registry.register_solver(Later, name="fd-later")
    try:
        scene = Scene(ra=1e3)
        assert Case("fd-later", scene, 21).key == run_key("fd-later", FD.version, 21, before,
                                                           scene.key())
        assert Case("fd-later", scene, 21, {"new_term": 0.5}).key != Case("fd-later", scene,
                                                                          21).key
    finally:
        registry.unregister_solver("fd-later")


KILLED_WRITER = textwrap.dedent("""
    import os, sys, time
    from cavitybench.harness import store
    st = store.ResultStore(sys.argv[1])
    row = {"solver": "x", "status": "converged", "resolution": 8, "scene": {}, "options": {}}
    st.write({**row, "key": "d" * 20, "nu_hot_mean": 1.0})
    real_replace = os.replace
    def slow_replace(src, dst):
        if str(dst).endswith("e" * 20 + ".json"):
            open(sys.argv[2], "w").close()   # tell the parent: temp written, rename pending
            time.sleep(60)
        real_replace(src, dst)
    store.os.replace = slow_replace
    st.write({**row, "key": "e" * 20, "nu_hot_mean": 2.0})
""")


def test_sigkill_between_temp_write_and_rename_leaves_store_complete(tmp_path):
    flag = tmp_path / "flag"
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(tmp_path / "s"),
                             str(flag)])
    deadline = time.time() + 60
    while not flag.exists():
        assert time.time() < deadline and proc.poll() is None, "writer did not get there"
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    st = ResultStore(tmp_path / "s")
    temps = [p for p in st.runs.iterdir() if p.name.startswith(".tmp-")]
    assert temps, "the temporary file should be left behind by the kill"
    df = st.load()
    assert list(df["key"]) == ["d" * 20]
    assert not st.has("e" * 20)


CONCURRENT_WRITER = textwrap.dedent("""
    import sys
    from cavitybench.harness.store import ResultStore
    st = ResultStore(sys.argv[1])
    tag = sys.argv[2]
    row = {"status": "converged", "resolution": 8, "scene": {}, "options": {}}
    for i in range(25):
        st.write({**row, "key": f"{tag}{i:019x}", "solver": tag, "nu_hot_mean": i})
        st.write({**row, "key": "5" * 20, "solver": "both", "nu_hot_mean": 7.0})
""")


def test_two_concurrent_writers_lose_nothing(tmp_path):
    procs = [subprocess.Popen([sys.executable, "-c", CONCURRENT_WRITER, str(tmp_path), tag])
             for tag in ("a", "b")]
    assert all(p.wait(timeout=120) == 0 for p in procs)
    df = ResultStore(tmp_path).load()
    assert len(df) == 51
    assert set(df["key"]) == {f"{t}{i:019x}" for t in "ab" for i in range(25)} | {"5" * 20}


def test_one_row_shape_options_as_columns_and_layout_1_migrated(tmp_path):
    """A fresh row and its stored copy decode alike (no NaN, JSON columns parsed); options
    are columns of the DataFrame; a row of layout 1 (no option columns) reads the same."""
    import pandas as pd

    from cavitybench.api.scene import Scene
    from cavitybench.harness.runner import Case, run_case

    st = ResultStore(tmp_path)
    fresh, _, _ = run_case(Case("fd", Scene(ra=1e3), 11), st)
    stored = st.get(fresh["key"])
    assert stored == fresh
    assert isinstance(stored["options"], dict) and isinstance(stored["scene"], dict)
    assert stored["option_wall_flux"] == "two_point"
    assert not any(isinstance(v, float) and v != v for v in stored.values())  # no NaN
    df = st.load()
    assert fresh["key"] in list(df[df.option_wall_flux == "two_point"].key)
    # layout 1 in a Parquet row file (stores before JSON rows): options only as JSON text, no
    # option columns
    path = st.runs / f"{fresh['key']}.json"
    old = pd.DataFrame([json.loads(path.read_text())])
    old = old.drop(columns=[c for c in old.columns if c.startswith("option_")])
    old["schema_version"] = 1
    old.to_parquet(st.runs / f"{fresh['key']}.parquet", index=False)
    path.unlink()
    assert fresh["key"] in st.keys()  # beside its companion run
    migrated = st.get(fresh["key"])
    assert migrated["option_wall_flux"] == "two_point" and migrated["options"] == fresh["options"]
    assert {k: v for k, v in migrated.items() if k != "schema_version"} == \
        {k: v for k, v in stored.items() if k != "schema_version"}


def test_files_follow_the_umask(tmp_path):
    st = ResultStore(tmp_path)
    st.write(_row("k1"), {"a": [1]})
    old = os.umask(0o022)
    try:
        st.write(_row("k2"), {"a": [1]})
    finally:
        os.umask(old)
    assert (st.runs / f"{_key('k2')}.json").stat().st_mode & 0o777 == 0o644
    assert (st.runs / f"{_key('k2')}.npz").stat().st_mode & 0o777 == 0o644
