"""The OpenFOAM adapter: the case the scene asks for (buoyancy, walls, grading), its result
through our metrics, and how a run of it ends (converged, max_steps, timeout)."""

import os
import time
from pathlib import Path

import pytest

from cavitybench.api.metrics import compute_metrics
from cavitybench.api.scene import Scene
from cavitybench.api.solver import Progress
from cavitybench.harness.runner import Case, solve_case


@pytest.fixture(autouse=True)
def openfoam_present(require_solver):
    require_solver("openfoam")


def _run(scene, n, progress=None, **options):
    sol, _ = solve_case(Case("openfoam", scene, n, options), progress)
    return sol, (compute_metrics(sol, scene.aspect) if sol.nu_hot_mean is not None else None)


def test_coarse_mesh_within_its_accuracy():
    # de Vahl Davis 1983 / Hortmann 1990 Ra = 1e5: Nu 4.5216, u_max 34.73, v_max 68.59;
    # 32^2, grading 4, central differences: measured +0.71 %, -0.29 %, +0.77 %
    sol, m = _run(Scene(ra=1e5), 32)
    assert sol.status == "converged", sol.run.reason
    assert abs(m["nu_hot_mean"] / 4.5216 - 1) < 0.01
    assert abs(m["u_max"] / 34.73 - 1) < 0.01 and abs(m["v_max"] / 68.59 - 1) < 0.01
    assert abs(m["nu_hot_mean"] - m["nu_cold_mean"]) < 1e-4  # energy balance of the FV
    assert sol.run.extra["program_cpu_s"]["buoyantBoussinesqSimpleFoam"] > 0
    assert "SIMPLE solution converged" in sol.run.extra["log_buoyantBoussinesqSimpleFoam"]


def test_refinement_converges_at_second_order():
    import math

    runs = [_run(Scene(ra=1e4), n)[1] for n in (8, 16, 32)]
    u = [m["u_max"] for m in runs]
    order = math.log2((u[0] - u[1]) / (u[1] - u[2]))
    # measured 2.24 (8/16/32) and 2.39 (16/32/64); Nu converges faster on these meshes
    # (3.5, 3.7: the second-order wall gradient's and the interior's errors partly cancel)
    assert 1.8 < order < 2.8, (u, order)
    nu = [m["nu_hot_mean"] for m in runs]
    # against Nu = 2.2448 (Hortmann, Peric & Scheuerer 1990, reference_data): the error
    # falls at least fourfold per halving
    errors = [abs(v - 2.2448) for v in nu]
    assert errors[1] < errors[0] / 4 and errors[2] < errors[1] / 4, errors


def test_conducting_walls_and_aspect_agree_with_fem():
    scene = Scene(ra=1e4, horizontal_walls="conducting", aspect=1.5)
    _, of = _run(scene, 32)
    fem_sol, _ = solve_case(Case("fem", scene, 24))
    fem = compute_metrics(fem_sol, scene.aspect)
    # measured 0.08 % (32^2) and 0.017 % (64^2) from fem's 1.939568 (itself converged to
    # 1e-6): the T = 1 - x profile on the horizontal walls lands face by face
    assert abs(of["nu_hot_mean"] / fem["nu_hot_mean"] - 1) < 2e-3


def test_iteration_limit_is_max_steps_with_the_residuals():
    sol, _ = _run(Scene(ra=1e5), 16, max_iterations=20)
    assert sol.status == "max_steps"
    assert "20 SIMPLE iterations" in sol.run.reason and "p_rgh" in sol.run.reason
    assert sol.run.steps == 20


def test_time_budget_ends_the_solver():
    """The solver's program ends with the budget. Only this test's own process tree is
    looked at (issue 32: another OpenFOAM run on the machine is none of its business); as a
    subreaper, the test keeps even a program that daemonised in that tree."""
    from cavitybench.api.external import adopt_orphans, descendants

    adopt_orphans()
    before = set(descendants())
    t0 = time.perf_counter()
    sol, _ = _run(Scene(ra=1e6), 128, Progress(time_budget=2.0))
    assert sol.status == "timeout" and "ended" in sol.run.reason
    assert time.perf_counter() - t0 < 15
    left = [p for p in descendants() if p not in before
            and b"buoyantBoussinesq" in _cmdline(Path(f"/proc/{p}"))]
    assert not left


def _cmdline(p):
    try:
        return (p / "cmdline").read_bytes()
    except OSError:
        return b""


def test_transient_history():
    scene = Scene(ra=1e4, mode="transient", t_end=0.03, history_interval=0.01)
    sol, m = _run(scene, 12)
    assert sol.status == "converged"
    h = sol.history
    assert list(h.t) == pytest.approx([0.0, 0.01, 0.02, 0.03])
    assert h.kinetic_energy[0] == 0 and all(h.kinetic_energy[1:] > 0)


def test_unavailable_says_how_to_install(monkeypatch):
    from cavitybench_solvers.openfoam import OpenFOAMSolver

    monkeypatch.setenv("PATH", "/nonexistent")
    assert "apt-get install -y openfoam" in OpenFOAMSolver.unavailable()
    monkeypatch.setenv("PATH", os.environ["PATH"])
