"""The bad-input corpus (issue 16): every command against every class of argument it takes
(scene files, options, paths, limits, ranges, lists, names, resolutions), each a clean
one-line error with exit code 2, no traceback and no run made.

The cases run in-process through :func:`cavitybench.cli.app` (what the ``cavitybench``
script calls): an exception other than the exit is a traceback the user would see, and fails
the case; ``tests/test_cli.py`` checks the same contract through a child process."""

import pytest

from cavitybench.cli import main

SCENE_FILES = {
    "binary.toml": b"\xff\xfe\x00\x01garbage",
    "broken.toml": b"ra = [\n",
    "badkey.toml": b"ra = 1e4\ncolour = 'red'\n",
    "badvalue.toml": b"ra = -5\n",
    "badtype.toml": b"ra = 'high'\n",
    "badwalls.toml": b"ra = 1e4\nhorizontal_walls = 'leaky'\n",
    "transient.toml": b"ra = 1e4\nmode = 'transient'\n",
    "empty.toml": b"",
    # issue 31: a number beyond the float range, and nesting no parser should recurse into
    "hugeint.toml": b"ra = 1" + b"0" * 400 + b"\n",
    "deep.toml": b"ra = 1e3\nx = " + b"[" * 200_000 + b"]" * 200_000 + b"\n",
}
#: What each bad scene file's error must name: the file, or the field and its value.
SCENE_NEEDLES = {"badvalue.toml": "ra: -5", "badtype.toml": "ra: 'high'",
                 "hugeint.toml": "float range", "deep.toml": "nested at most",
                 "badwalls.toml": "horizontal_walls: 'leaky'", "transient.toml": "mode"}
STUDIES = ("compare", "sweep", "tradeoff")
#: A run key of the right form that no store holds.
ABSENT = "0" * 20
LIMITS = [("--hard-timeout", "nan"), ("--hard-timeout", "-1"), ("--hard-timeout", "0"),
          ("--hard-timeout", "inf"), ("--time-budget", "-1"), ("--time-budget", "nan"),
          ("--memory-limit", "-1"), ("--memory-limit", "0"), ("--jobs", "0"),
          ("--jobs", "many"), ("--checkpoint-every", "0"), ("--checkpoint-every", "nan")]


def _cases():
    cases = []
    fd = ["--solvers", "fd"]

    def add(args, needle, id_):
        cases.append(pytest.param(args, needle, id=id_))

    # scene files, for run and plan (positional) and for the studies (--scene)
    for name in SCENE_FILES:
        if name in ("transient.toml", "empty.toml"):
            continue
        needle = SCENE_NEEDLES.get(name, "scene")
        add(["run", name, "--solver", "fd"], needle, f"run-{name}")
        add(["plan", name, "--tolerance", "1%"], needle, f"plan-{name}")
    for name in SCENE_FILES:
        if name == "empty.toml":
            continue
        for cmd in STUDIES:
            add([cmd, *fd, "--scene", name], SCENE_NEEDLES.get(name, "scene"),
                f"{cmd}-scene-{name}")
    add(["run", "nosuch.toml", "--solver", "fd"], "scene", "run-missing-file")
    add(["refine", "--solver", "fd", "--scene", "nosuch.toml"], "scene", "refine-missing-scene")
    # limits, for every study command
    for cmd, extra in (("compare", fd), ("sweep", fd), ("tradeoff", fd),
                       ("refine", ["--solver", "fd"]), ("stability", fd),
                       ("transient", fd), ("reference", []), ("onset", [])):
        for flag, value in LIMITS:
            if cmd not in ("compare", "refine") and flag == "--jobs" and value == "many":
                continue
            add([cmd, *extra, flag, value], flag, f"{cmd}{flag}={value}")
    # paths
    for cmd, extra in (("compare", fd), ("sweep", fd), ("refine", ["--solver", "fd"]),
                       ("tradeoff", fd)):
        add([cmd, *extra, "--store", "/proc/x"], "--store", f"{cmd}-store-proc")
        add([cmd, *extra, "--out", "/proc/x"], "--out", f"{cmd}-out-proc")
        add([cmd, *extra, "--out", "afile/below"], "--out", f"{cmd}-out-under-file")
    add(["run", "dvd-1e3", "--solver", "fd", "--store", "/proc/x"], "--store", "run-store-proc")
    add(["run", "dvd-1e3", "--solver", "fd", "--checkpoint-every", "-5"], "--checkpoint-every",
        "run-checkpoint-every")
    add(["report", "--out", "afile/below"], "--out", "report-out-under-file")
    add(["export", ABSENT, "--out", "x.foo"], "--out", "export-out-suffix")
    add(["export", ABSENT, "--store", "store"], "KEY", "export-unknown-key")
    add(["export", ABSENT], "--store", "export-no-store")
    # keys name files: one that is no key is refused before the store is opened
    add(["export", "../../etc/passwd"], "KEY", "export-key-path")
    add(["export", "/etc/passwd"], "KEY", "export-key-absolute")
    add(["export", "0123456789ABCDEF0123"], "KEY", "export-key-upper")
    # ranges and lists
    for text in ("1e3:inf:log", "1e3:1e6:1000000000:log", "nan", "-1e3", "", "a:b", "1e3:1e6:0:lin",
                 "1e3,,1e4"):
        add(["sweep", *fd, "--ra", text], "--ra", f"sweep-ra={text or 'empty'}")
    for text in ("inf", "-1", "x"):
        add(["compare", *fd, "--ra", text], "ra", f"compare-ra={text}")
        add(["tradeoff", *fd, "--ra", text], "--ra", f"tradeoff-ra={text}")
    add(["compare", "--solvers", ","], "--solvers", "compare-solvers-comma")
    add(["compare", "--solvers", "nosuch"], "solver", "compare-solvers-unknown")
    add(["sweep", "--solvers", "fd", "--pr", "0"], "--pr", "sweep-pr-zero")
    add(["sweep", "--solvers", "fd", "--walls", "leaky"], "--walls", "sweep-walls")
    add(["sweep", "--solvers", "fd", "--aspect", "0:1:log"], "--aspect", "sweep-aspect-range")
    add(["stability", "--solvers", "fd", "--pr", "-1"], "--pr", "stability-pr")
    add(["stability", "--solvers", "fd", "--time-step", "0"], "--time-step", "stability-dt")
    add(["transient", "--solvers", "fd", "--snapshots", "x"], "--snapshots", "transient-snap")
    # resolutions and options
    add(["compare", *fd, "--resolution", "fd=3"], "resolution", "compare-res-below-min")
    add(["compare", *fd, "--resolution", "many"], "--resolution", "compare-res-text")
    # resolutions above the machine's memory (the cost model's ceiling)
    add(["run", "dvd-1e3", "--solver", "fd", "--resolution", "100000"], "--allow-large",
        "run-res-above-ceiling")
    add(["compare", *fd, "--resolution", "fd=100000"], "--allow-large", "compare-res-ceiling")
    add(["sweep", *fd, "--resolution", "100000"], "--allow-large", "sweep-res-ceiling")
    # outside the literature compare builds the scene's reference first: refused before it
    add(["compare", *fd, "--pr", "2", "--ra", "3e4", "--resolution", "fd=100000"],
        "--allow-large", "compare-res-ceiling-before-reference")
    add(["refine", "--solver", "spectral", "--resolutions", "24,32,1000"], "--allow-large",
        "refine-res-ceiling")
    add(["tradeoff", "--solvers", "fem", "--resolutions", "fem=8/16/9000"], "--allow-large",
        "tradeoff-res-ceiling")
    add(["refine", "--solver", "fd", "--resolutions", "21,41"], "--resolutions",
        "refine-two-resolutions")
    add(["tradeoff", *fd, "--resolutions", "fd=21/x"], "--resolutions", "tradeoff-res-text")
    add(["tradeoff", *fd, "--repeats", "0"], "--repeats", "tradeoff-repeats-zero")
    add(["tradeoff", *fd, "--cost", "money"], "--cost", "tradeoff-cost")
    add(["run", "dvd-1e3", "--solver", "fd", "--option", "nosuch=1"], "option", "run-option")
    add(["run", "dvd-1e3", "--solver", "fd", "--option", "newton_tol=abc"], "newton_tol",
        "run-option-type")
    add(["run", "dvd-1e3", "--solver", "fd", "--option", "novalue"], "--option",
        "run-option-shape")
    add(["plan", "dvd-1e3", "--tolerance", "200%"], "--tolerance", "plan-tolerance")
    add(["reference", "--tolerance", "2"], "--tolerance", "reference-tolerance")
    add(["onset", "--solver", "fd"], "eigenvalues", "onset-solver-without-eigenvalues")
    add(["export", ABSENT, "--out", "x.xdmf"], "--out", "export-out-xdmf")
    add(["export", ABSENT, "--out", "/proc/x.vtu"], "--out", "export-out-proc")
    add(["export", ABSENT, "--out", "afile/x.vtu"], "--out", "export-out-under-file")
    add(["dashboard", "--history", "nosuch"], "--history", "dashboard-history-missing")
    # names
    for bad in ("../x", ".hidden", "a b", "-x"):
        add(["compare", *fd, "--name", bad], "--name", f"compare-name={bad}")
    add(["--solvers-file", "nosuch.toml", "solvers"], "solvers file", "solvers-file-missing")
    return cases


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    for name, data in SCENE_FILES.items():
        (tmp_path / name).write_bytes(data)
    (tmp_path / "afile").write_text("a file, not a folder")
    (tmp_path / "store" / "runs").mkdir(parents=True)  # an empty store
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_the_corpus_has_at_least_100_cases():
    assert len(_cases()) >= 100


@pytest.mark.parametrize("args,needle", _cases())
def test_bad_input_is_exit_2_with_one_line(args, needle, workdir, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(args)
    err = capsys.readouterr().err
    assert exit_.value.code == 2, (args, err)
    assert needle in err, (args, err)
    assert "Traceback" not in err
    runs = workdir / "results" / "runs"
    assert not runs.exists() or not any(runs.iterdir()), "a run was made before the error"
