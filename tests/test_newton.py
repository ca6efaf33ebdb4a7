import numpy as np
import pytest
import scipy.sparse as sp

from cavitybench.numerics.newton import (ApproximateFactorisation, NewtonFailure,
                                         ReusedFactorisation, continuation, newton_solve,
                                         ra_schedule)


def test_newton_converges_quadratically_on_a_small_system():
    def F(x):
        return np.array([x[0] ** 2 + x[1] ** 2 - 4, x[0] - x[1]])

    def update(x, Fx):
        J = np.array([[2 * x[0], 2 * x[1]], [1, -1]])
        return np.linalg.solve(J, Fx)

    res = newton_solve(F, update, np.array([1.0, 0.5]), tol=1e-12)
    assert res.x == pytest.approx([np.sqrt(2), np.sqrt(2)], abs=1e-12)
    h = res.history
    assert res.iterations <= 6 and h[-1] < 1e-12
    # quadratic convergence: the residual roughly squares from one iteration to the next
    assert h[-2] < 1e-3 and h[-1] < 10 * h[-2] ** 2 + 1e-15


def test_newton_reports_divergence():
    with pytest.raises(NewtonFailure, match="non-finite|no convergence|diverging"), \
            np.errstate(all="ignore"):
        newton_solve(lambda x: np.exp(x) + 1.0, lambda x, f: -np.ones_like(x) * 1e3,
                     np.zeros(1), max_iter=5)


def test_schedule_and_halving():
    assert ra_schedule(1e6, 10) == pytest.approx([1e3, 1e4, 1e5, 1e6])
    assert ra_schedule(500, 10) == [500]
    tried = []

    def solve_at(r, state):
        tried.append(r)
        if state is not None and r / state > 4:  # a stage fails when the jump is too large
            raise NewtonFailure("too far")
        return r

    state, stages = continuation(solve_at, 1e5, 100.0)
    assert state == 1e5 and stages[-1] == 1e5
    assert all(b / a <= 4 for a, b in zip(stages, stages[1:]))


def test_continuation_stall_is_reported():
    def solve_at(r, state):
        if r > 2e3:
            raise NewtonFailure("no convergence")
        return r

    with pytest.raises(NewtonFailure, match="continuation stall at Ra = 19") as err:
        continuation(solve_at, 1e4, 10.0)
    assert "no convergence" in str(err.value)  # the last converged Ra is just below 2e3


def test_continuation_first_stage_falls_back_towards_the_floor():
    from cavitybench.numerics.newton import NewtonFailure, continuation

    def solve_at(r, state):
        if state is None and r > 2e3:  # only close to the floor does the cold start work
            raise NewtonFailure("no convergence")
        return r

    state, stages = continuation(solve_at, 1e5, 10.0, start=1e4, first_floor=1e3)
    assert state == 1e5 and stages[0] < 2e3 and stages[-1] == 1e5
    with pytest.raises(NewtonFailure):
        continuation(solve_at, 1e5, 10.0, start=1e4)  # without the floor: reported failure


def _matrix(n, shift, seed=0):
    rng = np.random.default_rng(seed)
    A = sp.diags([-1.0, 4.0 + shift, -1.0], [-1, 0, 1], shape=(n, n)).tolil()
    A[0, n - 1] = rng.random()
    return A.tocsc()


def test_reused_factorisation_reuses_only_at_its_key_and_near_convergence():
    """Old factors precondition GMRES on a nearby matrix at the same key once the last update
    was small; a new key, a large last update or a failing GMRES factorise; every answer solves
    the current system."""
    n = 200
    b = np.ones(n)
    lin = ReusedFactorisation(rtol=1e-12, max_its=20, reuse_below=1e-2)
    x = lin.solve(_matrix(n, 0.0), b, key=1.0, iterate_norm=1.0)      # no factors yet
    assert lin.counters() == {"factorisations": 1, "reused": 0, "gmres_iterations": 0}
    lin.last_update = 1e-3                                             # near convergence
    A = _matrix(n, 1e-3)
    x = lin.solve(A, b, key=1.0, iterate_norm=1.0)
    assert lin.reused == 1 and lin.factorisations == 1 and lin.gmres_iterations > 0
    assert np.linalg.norm(A @ x - b) <= 1e-10 * np.linalg.norm(b)
    lin.last_update = 1e-3
    lin.solve(A, b, key=2.0, iterate_norm=1.0)                         # another stage
    assert lin.factorisations == 2
    lin.last_update = 0.5                                              # far from converged
    lin.solve(A, b, key=2.0, iterate_norm=1.0)
    assert lin.factorisations == 3
    lin.last_update = 1e-3
    rng = np.random.default_rng(5)                                     # GMRES cannot make it
    far = (sp.random(n, n, density=0.05, random_state=rng) * 3 + sp.identity(n)).tocsc()
    x = lin.solve(far, b, key=2.0, iterate_norm=1.0)
    assert lin.factorisations == 4 and lin.reused == 1
    assert np.linalg.norm(far @ x - b) <= 1e-10 * np.linalg.norm(b)
    assert lin.last_update == pytest.approx(np.linalg.norm(x))


def test_reused_factorisation_refines_or_replaces_poor_fresh_factors():
    """A ``factorise`` hook whose fresh solve misses ``fresh_rtol`` is refined by GMRES on its
    own factors (a slightly wrong LU: one factorisation); one that GMRES cannot rescue (factors
    of another matrix) is replaced by SuperLU with partial pivoting (two)."""
    import scipy.sparse.linalg as spla

    n = 200
    A, b = _matrix(n, 0.0), np.ones(n)
    near = ReusedFactorisation(rtol=1e-12, max_its=20,
                               factorise=lambda M: spla.splu((M * (1 + 1e-4)).tocsc()))
    x = near.solve(A, b, key=1.0, iterate_norm=1.0)
    assert np.linalg.norm(A @ x - b) <= 1e-12 * np.linalg.norm(b)
    assert near.factorisations == 1 and near.gmres_iterations > 0
    shuffle = sp.identity(n, format="csr")[np.random.default_rng(4).permutation(n)].tocsc()
    wrong = ReusedFactorisation(rtol=1e-12, max_its=5,
                                factorise=lambda M: spla.splu(shuffle))
    x = wrong.solve(A, b, key=1.0, iterate_norm=1.0)
    assert np.linalg.norm(A @ x - b) <= 1e-10 * np.linalg.norm(b)
    assert wrong.factorisations == 2


def _banded(n, seed=0):
    """A diagonally dominant matrix with a wide band (offsets up to 6)."""
    rng = np.random.default_rng(seed)
    offs = [-6, -3, -1, 0, 1, 3, 6]
    diags = [(-0.4 - 0.2 * rng.random(n - abs(k))) if k else 4.0 + rng.random(n) for k in offs]
    return sp.diags(diags, offs, shape=(n, n), format="csc")


def _tridiagonal_part(A):
    A = A.tocoo()
    keep = np.abs(A.row - A.col) <= 1
    return sp.csc_matrix((A.data[keep], (A.row[keep], A.col[keep])), shape=A.shape)


def test_approximate_factorisation_solves_to_rtol_and_keeps_its_factors():
    n = 300
    b = np.ones(n)
    lin = ApproximateFactorisation(_tridiagonal_part, rtol=1e-11, refresh_above=200)
    A = _banded(n)
    x = lin.solve(A, b)
    assert np.linalg.norm(A @ x - b) <= 1e-11 * np.linalg.norm(b)
    assert lin.factorisations == 1 and lin.reused == 0 and lin.gmres_iterations > 1
    A2 = _banded(n, seed=1)  # another matrix: the old factors still serve
    x = lin.solve(A2, b)
    assert np.linalg.norm(A2 @ x - b) <= 1e-11 * np.linalg.norm(b)
    assert lin.factorisations == 1 and lin.reused == 1
    lin.refresh_above = 1  # a solve that needed more iterations refreshes the next one
    lin.solve(A2, b)
    lin.solve(A2, b)
    assert lin.factorisations == 2


def test_approximate_factorisation_forcing_is_loose_far_from_the_root_and_tight_near_it():
    n = 300
    A = _banded(n)
    lin = ApproximateFactorisation(_tridiagonal_part, rtol=1e-12, forcing=True)
    b = np.ones(n)
    x = lin.solve(A, b)
    first = np.linalg.norm(A @ x - b) / np.linalg.norm(b)
    assert 1e-8 < first <= 0.1  # eta = 0.1 at a first solve: no more than needed
    b2 = 1e-7 * b  # the Newton residual fell by 1e7: eta = 0.9e-14, clipped to rtol
    x = lin.solve(A, b2)
    assert np.linalg.norm(A @ x - b2) <= 1e-12 * np.linalg.norm(b2)


def test_approximate_factorisation_reports_a_useless_preconditioner():
    n = 100
    rng = np.random.default_rng(3)
    A = (sp.random(n, n, density=0.2, random_state=rng) - 0.5 * sp.identity(n)).tocsc()
    lin = ApproximateFactorisation(lambda M: sp.identity(n, format="csc"), rtol=1e-12,
                                   restart=5)
    with pytest.raises(NewtonFailure, match="GMRES"):
        lin.solve(A, np.ones(n))


def test_approximate_factorisation_with_an_ordering_gives_the_same_solution():
    n = 300
    A, b = _banded(n), np.linspace(1.0, 2.0, n)
    perm = np.random.default_rng(4).permutation(n)
    plain = ApproximateFactorisation(_tridiagonal_part, rtol=1e-12)
    ordered = ApproximateFactorisation(_tridiagonal_part, rtol=1e-12, ordering=perm)
    x1, x2 = plain.solve(A, b), ordered.solve(A, b)
    assert np.linalg.norm(A @ x2 - b) <= 1e-12 * np.linalg.norm(b)
    assert np.allclose(x1, x2, rtol=0, atol=1e-10 * np.abs(x1).max())



def test_a_failed_jump_is_not_tried_again_from_the_same_state():
    """After a failure the rest of the schedule is replanned with the halved step (in log
    Ra): a jump that failed is not attempted again (the old rule went back to its plan after
    the half-way stage and failed 1e6 -> 1e8 a second time)."""
    failed = []

    def solve_at(r, state):
        if state is not None and r / state > 12:
            failed.append(r)
            raise NewtonFailure("too far")
        return r

    state, stages = continuation(solve_at, 1e8, 1e4, start=1e4)
    assert state == 1e8 and stages == pytest.approx([1e4, 1e5, 1e6, 1e7, 1e8])
    assert failed == pytest.approx([1e8, 1e6])  # ratios 1e4 and 100, each once


def test_a_hard_stage_shortens_the_steps_after_it():
    """A stage whose Newton took more than ``hard_stage`` iterations halves the following
    steps (in log Ra), so the jump that would fail is not tried; a solver that returns plain
    states keeps its plan and pays the failure."""
    from cavitybench.numerics.newton import NewtonResult

    failed = []

    def solve_at(r, state):
        if state is not None and r / state > 12 and r > 1e6:  # big jumps fail above 1e6
            failed.append(r)
            raise NewtonFailure("too far")
        return NewtonResult(r, 12 if r == 1e6 else 4, 0.0)  # the jump to 1e6 was laboured

    state, stages = continuation(solve_at, 1e8, 100.0, start=1e4)
    assert state == 1e8 and not failed
    assert stages == pytest.approx([1e4, 1e6, 1e7, 1e8])
    _, plain = continuation(lambda r, s: solve_at(r, s).x, 1e8, 100.0, start=1e4)
    assert plain == pytest.approx([1e4, 1e6, 1e7, 1e8]) and failed == pytest.approx([1e8])
