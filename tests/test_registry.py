"""Discovery through real entry points: ours, the plugin template, and a broken plugin."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cavitybench import InputError
from cavitybench.api.solver import Solver
from cavitybench.plugins import registry

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "examples" / "plugin_template"


def _cli(*args, env_path=None, check=True):
    import os

    env = dict(os.environ)
    if env_path:
        env["PYTHONPATH"] = os.pathsep.join([str(p) for p in env_path] +
                                            [env.get("PYTHONPATH", "")])
    code = "import sys; from cavitybench.cli import main; main(sys.argv[1:])"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          env=env, check=check)


def test_builtin_fd_found_through_entry_point():
    assert "fd" in registry.solver_names()
    e = registry.entry("fd")
    assert e.available and e.target == "cavitybench_solvers.fd:FiniteDifferenceSolver"


def test_listing_names_imports_nothing_heavy():
    code = ("import sys; from cavitybench import registry; registry.entries(); "
            "print(sorted(m for m in ('pde', 'numba', 'skfem') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


@pytest.fixture(scope="module")
def installed_template(tmp_path_factory):
    """The plugin template, really installed (pip, into a target directory)."""
    target = tmp_path_factory.mktemp("plugin_site")
    build = tmp_path_factory.mktemp("plugin_build")
    import shutil

    shutil.copytree(TEMPLATE, build / "src")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--no-build-isolation", "--target", str(target), str(build / "src")],
                   check=True)
    return target


def test_template_plugin_is_listed_and_runs(installed_template):
    out = _cli("solvers", "--json", env_path=[installed_template])
    infos = {i["name"]: i for i in json.loads(out.stdout)}
    assert infos["conduction"]["available"] and "fd" in infos
    run = _cli("run", "dvd-1e3", "--solver", "conduction", "--json",
               env_path=[installed_template])
    data = json.loads(run.stdout)
    assert data["status"] == "converged" and data["metrics"]["nu_hot_mean"] == 1.0


def test_template_plugin_passes_conformance(installed_template):
    code = ("from cavitybench.harness.conformance import check_solver; check_solver('conduction'); "
            "print('ok')")
    import os

    env = dict(os.environ, PYTHONPATH=str(installed_template))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.stdout.strip() == "ok", out.stderr


def test_broken_plugin_is_listed_unavailable(tmp_path):
    dist = tmp_path / "broken_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[cavitybench.solvers]\nbroken = no_such_module_anywhere:Solver\n")
    out = _cli("solvers", "--json", env_path=[tmp_path])
    infos = {i["name"]: i for i in json.loads(out.stdout)}
    assert not infos["broken"]["available"]
    assert "No module named 'no_such_module_anywhere'" in infos["broken"]["reason"]
    assert infos["fd"]["available"]
    bad = _cli("run", "dvd-1e3", "--solver", "broken", env_path=[tmp_path], check=False)
    assert bad.returncode == 2 and "unavailable" in bad.stderr and "Traceback" not in bad.stderr


def test_register_solver_by_hand():
    class Tiny(Solver):
        name = "tiny-test"
        description = "test"
        resolution_meaning = "n"
        default_resolution = 3
        min_resolution = 3
        refinement_ladder = (3, 5, 9)

        def solve(self, scene, resolution, options, progress):  # pragma: no cover
            raise NotImplementedError

    registry.register_solver(Tiny)
    try:
        assert registry.get_solver_class("tiny-test") is Tiny
    finally:
        registry.unregister_solver("tiny-test")
    with pytest.raises(InputError, match="solver"):
        registry.get_solver_class("tiny-test")


def test_an_option_whose_default_is_not_a_choice_is_refused_at_declaration():
    import pytest

    from cavitybench.api.solver import OptionSpec

    with pytest.raises(ValueError, match="default 'auto' is not one of"):
        OptionSpec("preconditioner", "auto", "x", choices=("amg", "lu"))


def test_the_solvers_command_has_an_availability_column(capsys, monkeypatch):
    """Issue 32: an unavailable solver is listed as such, with why and how to install it."""
    from cavitybench.cli import main

    monkeypatch.setenv("PATH", "/nonexistent")
    registry.forget_loaded()
    try:
        main(["solvers"])
    finally:
        registry.forget_loaded()
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:2] == ["solver", "available"]
    rows = {line.split()[0]: line.split()[1] for line in lines[1:] if not line.startswith(" ")}
    assert set(rows) == set(registry.solver_names()) and set(rows.values()) <= {"yes", "NO"}
    assert rows["openfoam"] == "NO" and rows["fd"] == "yes"
    assert "apt-get install -y openfoam" in next(line for line in lines if
                                                 line.startswith("openfoam"))
