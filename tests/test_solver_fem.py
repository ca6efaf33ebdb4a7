"""Verification of the finite-element solver (fast tier: coarse meshes)."""

import numpy as np
import pytest

from cavitybench.analysis import literature
from cavitybench.api.scene import Scene
from cavitybench.api.solver import Status
from cavitybench.harness.runner import Case, solve_case


def solve(ra, n, options=None, **kw):
    sol, _ = solve_case(Case("fem", Scene(ra=ra, **kw), n, options))
    return sol




@pytest.mark.parametrize("walls", ["adiabatic", "conducting"])
def test_conduction_nu_is_one_to_round_off(walls):
    sol = solve(0.0, 6, horizontal_walls=walls)
    assert abs(sol.nu_hot_mean - 1) < 1e-12 and abs(sol.nu_cold_mean - 1) < 1e-12
    y, nu = sol.wall_nu["hot"]
    assert np.max(np.abs(nu - 1)) < 1e-10  # the projected local flux too


def test_wall_flux_and_cavity_mean_flux_converge_together():
    """The wall Nu (consistent residual flux) and the cavity average of u T - dT/dx
    (element quadrature) agree in the limit; their gap shrinks at least at the fourth order
    of the wall means (measured 2.7e-4 at 12^2, 3.2e-6 at 24^2). Hot = cold alone would hold
    by symmetry at any accuracy."""
    from cavitybench.api.metrics import compute_metrics

    gaps = []
    for n in (12, 24):
        sol = solve(1e5, n)
        assert sol.nu_hot_mean == pytest.approx(sol.nu_cold_mean, rel=1e-10)
        gaps.append(abs(compute_metrics(sol)["nu_bar"] / sol.nu_hot_mean - 1))
    assert gaps[0] < 5e-4 and gaps[0] / gaps[1] > 16


@pytest.mark.parametrize("ra,n,tol", [(1e4, 16, 1e-3), (1e5, 16, 2e-3)])
def test_nu_against_hortmann_on_coarse_meshes(ra, n, tol):
    ref = literature.primary(ra, "nu_hot_mean")
    sol = solve(ra, n)
    assert sol.status == Status.CONVERGED
    assert abs(sol.nu_hot_mean / ref.value - 1) < tol


def test_nu_converges_with_mesh_refinement():
    ref = literature.primary(1e5, "nu_hot_mean").value
    errs = [abs(solve(1e5, n).nu_hot_mean - ref) for n in (8, 16)]
    assert errs[1] < errs[0] / 4


def _transient(ra, n, dt, t_end, interval=None):
    scene = Scene(ra=ra, mode="transient", t_end=t_end, history_interval=interval or t_end,
                  outputs=["metrics", "history"])
    sol, _ = solve_case(Case("fem", scene, n, {"dt": dt}))
    assert sol.status == Status.CONVERGED, sol.run.reason
    return sol


def test_transient_reaches_the_steady_state():
    trans = _transient(1e4, 6, 4e-3, 0.8, 0.01)
    steady = solve(1e4, 6)
    assert trans.nu_hot_mean == pytest.approx(steady.nu_hot_mean, rel=1e-8)
    assert trans.history.nu_hot.max() > 1.03 * trans.history.nu_hot[-1]  # one overshoot


def test_bdf2_temporal_order():
    """Nu_hot(t = 0.08), during the first rise, for dt, dt/2, dt/4 at a fixed mesh: observed
    order about 2 (2.07 here; with dt = 8e-3 as the coarsest step it is still 1.71, outside
    the asymptotic range of the impulsive start)."""
    nu = [_transient(1e4, 6, dt, 0.08).nu_hot_mean for dt in (4e-3, 2e-3, 1e-3)]
    p = np.log2(abs(nu[0] - nu[1]) / abs(nu[1] - nu[2]))
    assert 1.8 < p < 2.3, (nu, p)


@pytest.mark.parametrize("walls,aspect", [("adiabatic", 1.0), ("conducting", 1.5)])
def test_vectorised_assembly_equals_the_one_form_assembly(walls, aspect):
    """Residual and Jacobian from the vectorised assembly (:mod:`.assembly`: scalar P2 values,
    element matrices placed on the free block's pattern) equal scikit-fem's assembly of the
    single composite form; the free block Newton factorises is that Jacobian's free rows and
    columns in ``free_order``; a with_ra copy equals a model built at that Ra."""
    from cavitybench_solvers.fem.discretisation import TaylorHood

    m = TaylorHood(6, 1e5, 0.71, walls, aspect=aspect)
    z = m.conduction_state() + 0.1 * np.random.default_rng(0).standard_normal(m.N)
    R0, J0 = m.residual_monolithic(z), m.jacobian_monolithic(z)
    assert np.abs(m.residual(z) - R0).max() <= 1e-12 * np.abs(R0).max()
    assert abs(m.jacobian(z) - J0).max() <= 1e-12 * abs(J0).max()
    order = m.free_order
    assert np.array_equal(np.sort(order), np.setdiff1d(np.arange(m.N), m.dirichlet))
    assert abs(m.jacobian_free(z) - J0.tocsr()[order][:, order]).max() <= 1e-12 * abs(J0).max()
    other = TaylorHood(6, 1e3, 0.71, walls, aspect=aspect)
    assert np.abs(m.with_ra(1e3).residual(z) - other.residual_monolithic(z)).max() <= \
        1e-12 * np.abs(R0).max()


def test_mass_matrix_equals_the_one_form_mass():
    """The transient form's M (velocity mass from the scalar P2 mass, temperature mass, zero
    on the pressure) equals the composite form (u, v) + (T, s)."""
    import skfem as fem
    from skfem.helpers import dot

    from cavitybench_solvers.fem.discretisation import TaylorHood

    m = TaylorHood(5, 1e4, 0.71, aspect=1.3)
    basis, index = m.composite()
    M0 = fem.BilinearForm(lambda u, p, T, v, q, s, w: dot(u, v) + T * s).assemble(basis)
    assert abs(m.mass_matrix() - M0.tocsr()[index][:, index]).max() <= 1e-15


def test_assembly_chunk_size_does_not_change_the_jacobian():
    """The chunk of elements summed at a time is a memory knob: the Jacobian data agree to
    round-off for any chunk."""
    from cavitybench_solvers.fem.discretisation import TaylorHood

    m = TaylorHood(9, 1e5, 0.71)
    z = m.conduction_state() + 0.1 * np.random.default_rng(1).standard_normal(m.N)
    ref = m.assembly.jacobian_data(z, 7.1e4)
    for chunk in (1, 7, 100_000):
        data = m.assembly.jacobian_data(z, 7.1e4, chunk=chunk)
        assert np.abs(data - ref).max() <= 1e-13 * np.abs(ref).max()


@pytest.mark.parametrize("grading", [0.0, 1.0])
def test_locate_agrees_with_the_general_element_finder(grading):
    """The tensor-mesh point location finds a triangle containing each point, with the
    reference coordinates of scikit-fem's own inverse mapping (random points and the P2 node
    grid, whose points lie on edges and vertices)."""
    from cavitybench_solvers.fem.discretisation import TaylorHood

    m = TaylorHood(7, 1e4, 0.71, grading=grading)
    rng = np.random.default_rng(3)
    X, Y = np.meshgrid(m._x2, m._y2, indexing="ij")
    for pts in (rng.random((2, 400)), np.vstack([X.ravel(), Y.ravel()])):
        cells, loc = m.locate(pts)
        ref = m.bT.mapping.invF(pts[:, :, np.newaxis], tind=cells)[:, :, 0]
        np.testing.assert_allclose(loc, ref, atol=1e-12)
        assert np.all(loc >= -1e-10) and np.all(loc.sum(axis=0) <= 1 + 1e-10)
    interior = rng.random((2, 400))
    np.testing.assert_array_equal(m.locate(interior)[0], m.mesh.element_finder()(*interior))


def test_velocity_maxima_are_those_of_the_p2_field():
    """The refined u_max and v_max are the maxima of the P2 velocity along the mid-lines
    (dense evaluation through the solver's own line function), not of a parabola fit."""
    from cavitybench.api.metrics import compute_metrics

    sol, _ = solve_case(Case("fem", Scene(ra=1e5), 12))
    m = compute_metrics(sol)
    for name, axis in (("u", "y"), ("v", "x")):
        f = sol.fields.line_function(name, axis, 0.5)
        s, nodal = sol.fields.line(name, axis, 0.5)
        assert np.allclose(f(s), nodal, rtol=0, atol=1e-10 * np.abs(nodal).max())
        dense = f(np.linspace(0.0, 1.0, 20001)).max()
        assert m[f"{name}_max"] == pytest.approx(dense, rel=1e-7)
        assert m[f"{name}_max"] >= dense - 1e-12 * dense
