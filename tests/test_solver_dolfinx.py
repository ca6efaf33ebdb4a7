"""The DOLFINx adapter: fem's discretisation solved by DOLFINx, so on the same mesh with the
same quadrature it must give fem's discrete solution; with DOLFINx's exact quadrature the
difference is fem's under-integration, of high order."""

import pytest

from cavitybench.api.scene import Scene
from cavitybench.harness.runner import Case, solve_case

METRICS = ("nu_hot_mean", "nu_cold_mean", "u_max", "v_max", "psi_mid", "nu_max", "nu_bar",
           "psi_max")


@pytest.fixture(autouse=True)
def dolfinx_present(require_solver):
    require_solver("dolfinx")


def _metrics(solver, scene, n, **options):
    from cavitybench.api.metrics import compute_metrics

    sol, peak = solve_case(Case(solver, scene, n, options))
    assert sol.status == "converged", sol.run.reason
    return compute_metrics(sol, scene.aspect), sol


@pytest.mark.parametrize("n", [8, 16])
def test_dolfinx_reproduces_fem_on_the_same_mesh(n):
    scene = Scene(ra=1e5)
    fem, _ = _metrics("fem", scene, n)
    dx, sol = _metrics("dolfinx", scene, n)
    for m in METRICS:  # the issue asks 1e-6 in Nu; the same discrete problem gives round-off
        assert abs(dx[m] / fem[m] - 1) < 1e-9, (m, dx[m], fem[m])
    assert sol.run.extra["program_cpu_s"] > 0 and sol.run.setup_s > 0
    assert sol.run.peak_memory_mb > sol.run.extra["program_peak_rss_mb"]


def test_exact_quadrature_differs_from_fem_only_at_high_order():
    scene = Scene(ra=1e5)
    diffs = []
    for n in (8, 16):
        fem, _ = _metrics("fem", scene, n)
        exact, _ = _metrics("dolfinx", scene, n, quadrature_degree=6)
        diffs.append(abs(exact["nu_hot_mean"] / fem["nu_hot_mean"] - 1))
    # measured 5.8e-6 at 8^2 and 4.0e-8 at 16^2: a quadrature difference, falling fast
    assert diffs[0] < 2e-5 and diffs[1] < diffs[0] / 16, diffs


def test_conducting_walls_and_aspect_match_fem():
    scene = Scene(ra=1e4, aspect=2.0, horizontal_walls="conducting", pr=7.0)
    fem, _ = _metrics("fem", scene, 8)
    dx, _ = _metrics("dolfinx", scene, 8)
    for m in METRICS + ("psi_max", "u_max_y", "v_max_x"):
        assert abs(dx[m] / fem[m] - 1) < 1e-9, (m, dx[m], fem[m])


def test_unavailable_says_how_to_install(monkeypatch):
    import cavitybench_solvers.dolfinx as adapter

    monkeypatch.setattr(adapter, "_found", {})
    monkeypatch.setenv(adapter.PYTHON_ENV, "/nonexistent/python")
    reason = adapter.DolfinxSolver.unavailable()
    assert "cannot import dolfinx" in reason
    monkeypatch.setattr(adapter, "_found", {})
    monkeypatch.delenv(adapter.PYTHON_ENV)
    monkeypatch.setattr(adapter, "_has_dolfinx", lambda python: False)
    assert "apt-get install -y python3-dolfinx-real" in adapter.DolfinxSolver.unavailable()
    monkeypatch.setattr(adapter, "_found", {})
