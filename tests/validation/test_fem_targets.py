"""FEM accuracy targets of issue 4 that need finer meshes (slow tier)."""

import pytest

from cavitybench import reference
from cavitybench.metrics import compute_metrics
from cavitybench.runner import Case, solve_case
from cavitybench.scene import load_scene

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("preset,n,nu_tol,vel_tol", [
    ("dvd-1e4", 32, 1e-4, 2e-3), ("dvd-1e5", 32, 1e-4, 3e-3), ("dvd-1e6", 32, 1e-4, 1e-3),
    ("lequere-1e7", 48, 5e-4, 2e-3)])
def test_fem_against_primary_references(preset, n, nu_tol, vel_tol):
    scene = load_scene(preset)
    m = compute_metrics(solve_case(Case("fem", scene, n))[0])
    for q, tol in (("nu_hot_mean", nu_tol), ("u_max", vel_tol), ("v_max", vel_tol)):
        ref = reference.primary(scene.ra, q)
        assert abs(m[q] / ref.value - 1) <= tol, (q, m[q], ref.value)
