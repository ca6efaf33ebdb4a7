"""Verification of the finite-difference solver, step by step (issue: FD verification list)."""

import math

import numpy as np
import pytest

from cavitybench.analysis import literature
from cavitybench.api.scene import Scene
from cavitybench.api.solver import Progress, Status
from cavitybench.harness.runner import Case, solve_case


def solve(ra, n, **scene_kw):
    options = scene_kw.pop("options", None)
    sol, _ = solve_case(Case("fd", Scene(ra=ra, **scene_kw), n, options))
    return sol




@pytest.mark.parametrize("walls", ["adiabatic", "conducting"])
@pytest.mark.parametrize("aspect", [1.0, 2.0])
def test_pure_conduction_gives_nu_one_to_round_off(walls, aspect):
    sol = solve(0.0, 17, horizontal_walls=walls, aspect=aspect)
    assert sol.status == Status.CONVERGED
    assert abs(sol.nu_hot_mean - 1) < 1e-12 and abs(sol.nu_cold_mean - 1) < 1e-12
    T = sol.fields["T"]
    assert np.max(np.abs(T - (1 - sol.fields.x)[:, None])) < 1e-12
    assert np.max(np.abs(sol.fields["u"])) < 1e-12


def test_observed_order_of_nu_at_ra_1e4():
    """Three grids, refinement ratio 2 in h: p = log2((N1 - N2) / (N2 - N3))."""
    nu = [solve(1e4, n).nu_hot_mean for n in (41, 81, 161)]
    p = math.log((nu[0] - nu[1]) / (nu[1] - nu[2])) / math.log(2)
    assert 1.8 <= p <= 2.2, (nu, p)


@pytest.mark.parametrize("ra", [1e3, 1e4, 1e5])
def test_nu_within_one_percent_at_81(ra):
    ref = literature.primary(ra, "nu_hot_mean")
    assert ref.usable_as_criterion
    sol = solve(ra, 81)
    assert abs(sol.nu_hot_mean / ref.value - 1) < 0.01


def test_wall_flux_and_cavity_mean_flux_converge_together():
    """At steady state the heat through every vertical line is the same, so the wall Nu and
    the cavity average of the horizontal flux u T - dT/dx (nu_bar) must agree in the limit;
    their gap is a discretisation error of the wall flux and shrinks at second order
    (measured 2.05e-3 at 41, 4.9e-4 at 81: order 2.07). Hot = cold alone would hold by the
    scheme's centro-symmetry at any accuracy."""
    from cavitybench.api.metrics import compute_metrics

    gaps = []
    for n in (41, 81):
        sol = solve(1e5, n)
        assert sol.nu_hot_mean == pytest.approx(sol.nu_cold_mean, rel=1e-10)
        gaps.append(abs(compute_metrics(sol)["nu_bar"] / sol.nu_hot_mean - 1))
    assert gaps[0] < 3e-3
    assert 1.7 < np.log2(gaps[0] / gaps[1]) < 2.3


def test_steady_and_transient_agree():
    steady = solve(1e4, 21)
    trans = solve(1e4, 21, mode="transient", t_end=3.0, steady_tol=1e-6,
                  outputs=["metrics", "history"])
    assert trans.status == Status.CONVERGED and "steady" in trans.run.reason
    assert trans.nu_hot_mean == pytest.approx(steady.nu_hot_mean, rel=1e-7)
    for name in ("u", "T"):
        a, b = steady.fields[name], trans.fields[name]
        assert np.max(np.abs(a - b)) < 1e-6 * max(np.max(np.abs(a)), 1)
    h = trans.history
    # seed Figure 4 at Ra = 1e4: Nu_m rises, overshoots once, settles
    assert h.nu_hot.max() > 1.05 * h.nu_hot[-1]
    assert np.max(h.max_div) < 1e-9


def test_newton_failure_is_a_diverged_result_not_an_exception():
    sol = solve(1e6, 21, options={"continuation_factor": 1e4, "max_newton": 2})
    assert sol.status == Status.DIVERGED
    assert "Newton" in sol.run.reason or "continuation" in sol.run.reason


def test_time_budget_gives_timeout():
    from cavitybench_solvers.fd import FiniteDifferenceSolver

    scene = Scene(ra=1e4, mode="transient", t_end=5.0)
    sol = FiniteDifferenceSolver().solve(scene, 21, FiniteDifferenceSolver.resolve_options(),
                                         Progress(time_budget=0.05))
    assert sol.status == Status.TIMEOUT and sol.history is not None


def test_tall_cavity_with_conducting_walls_runs():
    sol = solve(1e4, 21, aspect=2.0, horizontal_walls="conducting")
    assert sol.status == Status.CONVERGED
    assert sol.fields.y[-1] == pytest.approx(2.0)
    assert sol.nu_hot_mean > 1.0


def _jacobian_by_sparse_algebra(op, X, scale, perm):
    """The Newton matrix as the solver assembled it before NewtonMatrix: sparse-matrix algebra,
    diags(s) @ (A - N(X)) with rows and columns permuted, N from row-scaled copies of the
    difference operators."""
    import scipy.sparse as sp

    n = op.n
    m = op.interior.astype(float)

    def rows_scaled(M, a):
        out = M.copy()
        out.data = out.data * a[np.repeat(np.arange(n), np.diff(M.indptr))]
        return out

    psi = X[:n]
    blocks = []
    for f in (X[n:2 * n], X[2 * n:]):
        d_psi = rows_scaled(op.Dy, m * (op.Dx @ f)) - rows_scaled(op.Dx, m * (op.Dy @ f))
        d_f = rows_scaled(op.Dx, m * (op.Dy @ psi)) - rows_scaled(op.Dy, m * (op.Dx @ psi))
        blocks.append((d_psi, d_f))
    (w_psi, w_om), (t_psi, t_T) = blocks
    N = sp.bmat([[sp.csr_matrix((n, n)), None, None], [w_psi, w_om, None],
                 [t_psi, None, t_T]], format="csr")
    J = sp.diags(scale) @ (op.A - N).tocsc()
    return J[perm][:, perm].tocsc()


@pytest.mark.parametrize("walls,vorticity,aspect", [("adiabatic", "thom", 1.0),
                                                    ("conducting", "jensen", 2.0)])
def test_newton_matrix_is_the_sparse_algebra_to_the_last_bit(walls, vorticity, aspect):
    """NewtonMatrix (index arithmetic on a fixed pattern) gives the same CSC arrays, bit for
    bit, as the sparse-matrix expression it replaces, for the conduction state (where N has
    exact zeros to drop), a random state, and one with a NaN: so runs are unchanged."""
    from cavitybench_solvers.fd.discretisation import Grid, NewtonMatrix, VorticityStreamfunctionFD
    from cavitybench_solvers.fd.newton import LinearSolver, _row_scale

    op = VorticityStreamfunctionFD(Grid.square_spacing(11, aspect), 1e5, 0.71, walls, vorticity)
    scale, perm = _row_scale(op), LinearSolver(op.n).perm
    matrix = NewtonMatrix(op, row_scale=scale, perm=perm)
    rng = np.random.default_rng(7)
    random_state = rng.standard_normal(3 * op.n)
    with_nan = random_state.copy()
    with_nan[op.n + 40] = np.nan
    for X in (op.conduction_state(), random_state, with_nan):
        got, want = matrix(X), _jacobian_by_sparse_algebra(op, X, scale, perm)
        assert np.array_equal(got.indptr, want.indptr)
        assert np.array_equal(got.indices, want.indices)
        assert np.array_equal(got.data.view(np.int64), want.data.view(np.int64))  # bits
    unscaled = _jacobian_by_sparse_algebra(op, random_state, np.ones(3 * op.n),
                                           np.arange(3 * op.n))
    assert (op.jacobian(random_state) != unscaled).nnz == 0
