"""cavitybench.plugins.entrypoints: what a process finds is what installed metadata lists, cache or not.

The processes are fresh interpreters with a cache directory of their own and a plugin
directory on ``PYTHONPATH``: installing, reinstalling and removing a plugin there must each
show in the next process, and a damaged or unwritable cache must change nothing but speed.
"""

import importlib.metadata
import json
import os
import subprocess
import sys

import pytest

from cavitybench.plugins import entrypoints

LIST = ("import json, sys\n"
        "from cavitybench import entrypoints\n"
        "eps = entrypoints.entry_points('cavitybench.solvers')\n"
        "print(json.dumps({'eps': {n: e.value for n, e in eps.items()},\n"
        "                  'metadata_imported': 'importlib.metadata' in sys.modules}))\n")


def _listing(cache, plugins, code=LIST, *more_paths):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(plugins), *map(str, more_paths),
                                                       os.environ.get("PYTHONPATH", "")]))
    env[entrypoints.CACHE_ENV] = str(cache)
    out = subprocess.run([sys.executable, "-P", "-c", code], capture_output=True, text=True,
                         env=env, check=True)
    return json.loads(out.stdout)


def _install(plugins, name, value, version="0.1"):
    dist = plugins / f"{name}-{version}.dist-info"
    dist.mkdir(exist_ok=True)
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    (dist / "entry_points.txt").write_text(f"[cavitybench.solvers]\n{name} = {value}\n")
    return dist


def _installed():
    """The solvers group as importlib.metadata lists it in this process."""
    return {ep.name: ep.value
            for ep in importlib.metadata.entry_points(group="cavitybench.solvers")}


def test_a_warm_cache_lists_what_metadata_lists_without_importing_it(tmp_path):
    cache, plugins = tmp_path / "cache", tmp_path / "plugins"
    plugins.mkdir()
    cold = _listing(cache, plugins)
    warm = _listing(cache, plugins)
    assert cold["eps"] == warm["eps"] == _installed()
    assert cold["metadata_imported"] and not warm["metadata_imported"]
    assert len(list(cache.glob("entry-points-*.json"))) == 1


def test_processes_with_other_paths_keep_their_own_file(tmp_path):
    # a command and its run children alternate; neither may cost the other its warm cache
    cache, plugins, other = tmp_path / "cache", tmp_path / "plugins", tmp_path / "other"
    plugins.mkdir()
    other.mkdir()
    _listing(cache, plugins)
    _listing(cache, plugins, LIST, other)
    assert not _listing(cache, plugins)["metadata_imported"]
    assert not _listing(cache, plugins, LIST, other)["metadata_imported"]
    assert len(list(cache.glob("entry-points-*.json"))) == 2


def test_installing_reinstalling_and_removing_a_plugin_show_in_the_next_process(tmp_path):
    cache, plugins = tmp_path / "cache", tmp_path / "plugins"
    plugins.mkdir()
    assert "tiny" not in _listing(cache, plugins)["eps"]
    dist = _install(plugins, "tiny", "tiny_plugin:Solver")
    assert _listing(cache, plugins)["eps"]["tiny"] == "tiny_plugin:Solver"
    # rewritten in place, as a reinstall of the same version may do
    (dist / "entry_points.txt").write_text("[cavitybench.solvers]\ntiny = tiny_plugin.v2:Solver\n")
    assert _listing(cache, plugins)["eps"]["tiny"] == "tiny_plugin.v2:Solver"
    for f in dist.iterdir():
        f.unlink()
    dist.rmdir()
    assert "tiny" not in _listing(cache, plugins)["eps"]


def test_a_damaged_cache_file_is_scanned_over_and_replaced(tmp_path):
    cache, plugins = tmp_path / "cache", tmp_path / "plugins"
    plugins.mkdir()
    _listing(cache, plugins)
    (path,) = cache.glob("entry-points-*.json")
    for damage in ('{"format": 1, "state": ', '[1, 2]', '{"format": 1, "state": "x"}',
                   "\xff\xfe"):
        path.write_text(damage, encoding="latin-1")
        out = _listing(cache, plugins)
        assert out["eps"] == _installed() and out["metadata_imported"]
        assert json.loads(path.read_text())["groups"]["cavitybench.solvers"]


def test_an_unwritable_or_disabled_cache_scans_every_time(tmp_path):
    plugins = tmp_path / "plugins"
    plugins.mkdir()
    blocked = tmp_path / "a-file"
    blocked.write_text("not a directory")
    for cache in (blocked, ""):
        for _ in range(2):
            out = _listing(cache, plugins)
            assert out["eps"] == _installed() and out["metadata_imported"]
    assert blocked.read_text() == "not a directory"


@pytest.mark.parametrize("value, expected", [
    ("json:loads", "loads"),
    ("os.path:join", "join"),
    ("collections:OrderedDict.fromkeys", "fromkeys"),
    ("json", "json"),
    ("json:dumps [extra]", "dumps"),
])
def test_load_names_the_object_importlib_metadata_names(value, expected):
    ours = entrypoints.EntryPoint("x", value, "g").load()
    theirs = importlib.metadata.EntryPoint("x", value, "g").load()
    assert ours == theirs and getattr(ours, "__name__", "").endswith(expected)


def test_a_value_that_is_no_object_reference_is_refused():
    with pytest.raises(ValueError, match="not module:attr"):
        entrypoints.EntryPoint("x", "not a reference!", "g").load()


def test_path_state_moves_with_a_new_distribution(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "path", [str(tmp_path)])
    before = entrypoints.path_state()
    assert entrypoints.path_state() == before
    _install(tmp_path, "tiny", "tiny_plugin:Solver")
    assert entrypoints.path_state() != before
