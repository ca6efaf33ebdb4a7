"""The command protocol (cavitybench.plugins.command): an external program as a solver, registered
by a solvers file named explicitly; conformance of the shipped example; every way a program
can fail is a failure row with its reason; an overrun ends the program's whole group."""

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cavitybench.api.scene import Scene
from cavitybench.base.errors import InputError
from cavitybench.harness.conformance import check_solver
from cavitybench.harness.execution import run_cases
from cavitybench.harness.runner import Case
from cavitybench.harness.store import ResultStore
from cavitybench.plugins import registry
from cavitybench.plugins.command import SOLVERS_FILE_ENV, load_solvers_file

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "command_solver" / "solvers.toml"
MISBEHAVING = Path(__file__).with_name("data") / "misbehaving_program.py"
MODES = ("crash", "hang", "spawn-and-hang", "nothing", "garbage", "bad-status", "bad-shape",
         "nan", "diverged", "daemon")


@pytest.fixture
def solvers_file(monkeypatch):
    def use(path):
        monkeypatch.setenv(SOLVERS_FILE_ENV, str(path))
        registry.forget_loaded()
        return path
    yield use
    monkeypatch.delenv(SOLVERS_FILE_ENV, raising=False)
    registry.forget_loaded()


def _misbehaving_file(tmp_path) -> Path:
    text = ""
    for mode in MODES:
        text += f"""
[solvers.bad-{mode}]
command = ["{{python}}", "{MISBEHAVING}", "{mode}", "{{input}}", "{{output}}"]
description = "misbehaves: {mode}"
resolution_meaning = "nodes per side"
default_resolution = 5
min_resolution = 3
refinement_ladder = [5, 9, 17]
"""
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


def cli(*args, cwd=None, env=None):
    code = "import sys; from cavitybench.cli import main; main(sys.argv[1:])"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, **(env or {})})


def test_example_program_conforms(solvers_file):
    solvers_file(EXAMPLE)
    assert "stream-fd" in registry.available_solvers()
    check_solver("stream-fd")


def test_example_end_to_end_through_the_cli(tmp_path):
    out = cli("--solvers-file", str(EXAMPLE), "run", "dvd-1e4", "--solver", "stream-fd",
              "--resolution", "21", "--store", str(tmp_path / "s"), "--json")
    # converged, but 3 % off at 21 nodes, which its error bar says: under-resolved, exit 4
    assert out.returncode == 4, out.stderr
    data = json.loads(out.stdout)
    assert data["status"] == "converged"
    m = data["metrics"]
    # de Vahl Davis 1983 Ra = 1e4: Nu 2.243, u_max 16.178, v_max 19.617; 21 nodes, second
    # order: within 5 % (measured 3.2 %, 3.5 %, 3.2 %), and both walls carry the same flux
    assert abs(m["nu_hot_mean"] / 2.243 - 1) < 0.05
    assert abs(m["u_max"] / 16.178 - 1) < 0.05 and abs(m["v_max"] / 19.617 - 1) < 0.05
    assert abs(m["nu_hot_mean"] - m["nu_cold_mean"]) < 1e-8
    assert data["timing"]["cpu_s"] > 0 and data["peak_memory_mb"] > 0


def test_example_converges_at_second_order(solvers_file):
    solvers_file(EXAMPLE)
    from cavitybench.harness.runner import solve_case

    scene = Scene(ra=1e3)
    nus = [solve_case(Case("stream-fd", scene, n))[0].nu_hot_mean for n in (9, 17, 33)]
    order = math.log2((nus[0] - nus[1]) / (nus[1] - nus[2]))
    # second order with a third-order term still visible: measured 2.37 (9/17/33) and 2.42
    # (11/21/41); a first-order wall flux or a wrong wall vorticity gives about 1
    assert 1.9 < order < 2.6, (nus, order)
    # and towards the right value: Richardson from the two finest against Nu = 1.118 (de
    # Vahl Davis 1983), within its three digits
    extrapolated = nus[2] + (nus[2] - nus[1]) / (2**order - 1)
    assert abs(extrapolated - 1.118) < 1e-3, extrapolated


def test_solvers_file_is_never_read_from_the_current_folder(tmp_path):
    (tmp_path / "solvers.toml").write_text(EXAMPLE.read_text())
    env = {k: v for k, v in os.environ.items() if k != SOLVERS_FILE_ENV}
    out = subprocess.run([sys.executable, "-m", "cavitybench.cli", "solvers"], cwd=tmp_path,
                         capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert "stream-fd" not in out.stdout


@pytest.mark.parametrize("text,needle", [
    ("[solvers.x]\ncommand = []\n", "solvers.x.description"),
    ("nonsense = 1\n", "[solvers.NAME]"),
    ("[solvers.x\n", "TOML"),
    ("[solvers.fd]\n", "fd"),
])
def test_bad_solvers_file_exit_2(tmp_path, text, needle):
    path = tmp_path / "s.toml"
    path.write_text(text)
    out = cli("--solvers-file", str(path), "solvers")
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    assert needle in out.stderr


@pytest.mark.parametrize("field,value,needle", [
    ("refinement_ladder", "[5, 3, 9]", "refinement_ladder"),
    ("min_resolution", "'five'", "min_resolution"),
    ("modes", "['sometimes']", "modes"),
    ("colour", "'red'", "colour"),
])
def test_bad_entry_fields_named(tmp_path, field, value, needle):
    base = {"command": '["prog", "{input}", "{output}"]', "description": "'d'",
            "resolution_meaning": "'n'", "default_resolution": "5", "min_resolution": "3",
            "refinement_ladder": "[5, 9, 17]"}
    base[field] = value
    path = tmp_path / "s.toml"
    path.write_text("[solvers.mine]\n" + "".join(f"{k} = {v}\n" for k, v in base.items()))
    with pytest.raises(InputError, match=needle):
        load_solvers_file(path)


def test_every_misbehaviour_is_a_failure_row(tmp_path, solvers_file, monkeypatch):
    monkeypatch.setenv("MISBEHAVING_PIDFILE", str(tmp_path / "daemon.pid"))
    solvers_file(_misbehaving_file(tmp_path))
    store = ResultStore(tmp_path / "store")
    scene = Scene(ra=1e3, name="misbehave")
    cases = [Case(f"bad-{mode}", scene) for mode in MODES]
    t0 = time.perf_counter()
    rows = run_cases(cases, store, jobs=2, hard_timeout=6.0)
    assert time.perf_counter() - t0 < 60
    by = {r["solver"]: r for r in rows.values()}
    expect = {"crash": ("error", "giving up"), "hang": ("timeout", "hard time limit"),
              "spawn-and-hang": ("timeout", "hard time limit"),
              "nothing": ("error", "wrote no result"), "garbage": ("error", "npz"),
              "bad-status": ("error", "status 'fine'"), "bad-shape": ("error", "shape"),
              "nan": ("error", "non-finite"), "diverged": ("diverged", "residual grew"),
              "daemon": ("error", "wrote no result")}
    for mode, (status, needle) in expect.items():
        row = by[f"bad-{mode}"]
        assert row["status"] == status, (mode, row["status"], row["reason"])
        assert needle in row["reason"], (mode, row["reason"])


def test_overrun_ends_the_programs_whole_group(tmp_path, solvers_file):
    solvers_file(_misbehaving_file(tmp_path))
    store = ResultStore(tmp_path / "store")
    case = Case("bad-spawn-and-hang", Scene(ra=1e3))
    rows = run_cases([case], store, hard_timeout=3.0)
    assert next(iter(rows.values()))["status"] == "timeout"
    time.sleep(0.5)
    left = [p for p in Path("/proc").iterdir() if p.name.isdigit()
            and _cmdline(p).endswith("time.sleep(3600)")
            or "misbehaving_program.py spawn-and-hang" in _cmdline(p)]
    assert not left, "the program or its grandchild outlived the run"


def _gone(pid: int, within: float = 5.0) -> bool:
    """Whether process ``pid`` has ended (or is a zombie) within ``within`` seconds."""
    deadline = time.time() + within
    while time.time() < deadline:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                if fh.read().rsplit(")", 1)[-1].split()[0] == "Z":
                    return True
        except OSError:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("how", ["study", "run"])
def test_a_daemon_a_program_leaves_ends_with_its_run(tmp_path, solvers_file, monkeypatch, how):
    """Issue 31: before, a program could start a grandchild in a session of its own (setsid),
    which outlived `run`, the study and --hard-timeout. The run's process is a subreaper now
    and ends every descendant it adopted."""
    from cavitybench.cli import main

    pidfile = tmp_path / "daemon.pid"
    monkeypatch.setenv("MISBEHAVING_PIDFILE", str(pidfile))
    solvers_file(_misbehaving_file(tmp_path))
    if how == "study":
        run_cases([Case("bad-daemon", Scene(ra=1e3))], ResultStore(tmp_path / "store"))
    else:
        with pytest.raises(SystemExit):
            main(["run", "dvd-1e3", "--solver", "bad-daemon"])
    pid = int(pidfile.read_text())
    assert _gone(pid), "the daemon outlived its run"


def test_a_run_ends_with_its_study_even_a_study_killed_with_sigkill(tmp_path):
    """Issue 31: before, after SIGKILL of a study its running child went on with no limit.
    The child has the parent-death signal: it gets SIGTERM and ends its program with it."""
    import signal

    from cavitybench.api.external import descendants

    solvers = _misbehaving_file(tmp_path)
    code = ("import sys; from cavitybench.cli import main; main(sys.argv[1:])")
    proc = subprocess.Popen([sys.executable, "-c", code, "--solvers-file", str(solvers),
                             "sweep", "--solvers", "bad-hang", "--ra", "1e3", "--store",
                             str(tmp_path / "s"), "--out", str(tmp_path / "o")],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline, tree = time.time() + 60, []
    while time.time() < deadline:
        tree = descendants(proc.pid)
        if any("misbehaving_program.py hang" in _cmdline(Path(f"/proc/{p}")) for p in tree):
            break
        time.sleep(0.1)
    assert tree, "the study never started its run"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert all(_gone(p, within=10.0) for p in tree), json.dumps(
        {p: _cmdline(Path(f"/proc/{p}")) for p in tree})


def _cmdline(proc: Path) -> str:
    try:
        return (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode().strip()
    except OSError:
        return ""


def test_cooperative_budget_is_a_timeout_row(tmp_path, solvers_file):
    solvers_file(_misbehaving_file(tmp_path))
    from cavitybench.api.solver import Progress
    from cavitybench.harness.runner import solve_case

    t0 = time.perf_counter()
    sol, _ = solve_case(Case("bad-hang", Scene(ra=1e3)), Progress(time_budget=1.0))
    assert sol.status == "timeout" and "program ended" in sol.run.reason
    assert time.perf_counter() - t0 < 10


def test_external_codes_are_not_in_the_default_solver_set(solvers_file):
    from cavitybench.cli.grammar import parse_solvers

    solvers_file(EXAMPLE)
    default = parse_solvers(None)
    assert "stream-fd" not in default
    assert "openfoam" not in default and "dolfinx" not in default
    assert {"fd", "fem", "spectral"} <= set(default)
    assert parse_solvers("stream-fd,fd") == ["stream-fd", "fd"]  # named, they run
