"""FEM accuracy targets of issue 4 that need finer meshes (slow tier)."""

import pytest

from cavitybench.analysis import literature
from cavitybench.api.metrics import compute_metrics
from cavitybench.api.scene import load_scene
from cavitybench.harness.runner import Case, solve_case

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("preset,n,nu_tol,vel_tol", [
    ("dvd-1e4", 32, 1e-4, 2e-3), ("dvd-1e5", 32, 1e-4, 3e-3), ("dvd-1e6", 32, 1e-4, 1e-3),
    ("lequere-1e7", 48, 5e-4, 2e-3)])
def test_fem_against_primary_references(preset, n, nu_tol, vel_tol):
    scene = load_scene(preset)
    m = compute_metrics(solve_case(Case("fem", scene, n))[0])
    for q, tol in (("nu_hot_mean", nu_tol), ("u_max", vel_tol), ("v_max", vel_tol)):
        ref = literature.primary(scene.ra, q)
        assert abs(m[q] / ref.value - 1) <= tol, (q, m[q], ref.value)


def test_fem_coarsest_mesh_for_the_ra1e6_nu_target():
    """Issue 4's speed goal is timed on the coarsest mesh with Nu within 0.01 % at Ra = 1e6:
    29^2 with the cosine grading at 0.8 (measured: among the gradings tried, 0.6 to 1.0 on
    26^2 to 30^2, 0.8 gave the highest Nu on every mesh; on 28^2 it gives -0.0101 %, and a
    parabola through 0.7, 0.8, 0.9 peaks below the target). The velocity maxima on this mesh are
    not within the 0.1 % target (v_max about -0.2 %); 32^2 meets both (above)."""
    scene = load_scene("dvd-1e6")
    m = compute_metrics(solve_case(Case("fem", scene, 29, {"grading": 0.8}))[0])
    ref = literature.primary(scene.ra, "nu_hot_mean")
    assert abs(m["nu_hot_mean"] / ref.value - 1) <= 1e-4, (m["nu_hot_mean"], ref.value)
