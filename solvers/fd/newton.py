"""Steady state of the finite-difference equations by Newton's method with continuation in Ra.

The Jacobian is sparse (:meth:`VorticityStreamfunctionFD.jacobian`). Each Newton step solves it
with SuperLU. For speed the unknowns are interleaved per node (psi, omega, T of one node
together) and factorised with a minimum-degree ordering on A + A^T without pivoting (every
diagonal entry is nonzero); one step of iterative refinement follows. Should that factorisation
fail or give a non-finite step, the step is redone with SuperLU's default (COLAMD with partial
pivoting). Rows are scaled by h^2 so that boundary rows and interior rows are of one size.

Continuation: Ra is raised from 1e3 (or the target, if lower) by ``continuation_factor`` per
stage, each stage started from the previous solution; a stage that fails is retried with the
step in log Ra halved, down to a minimum, after which the run is reported as diverged
("continuation stall"). Grid sequencing: on fine grids the solution is first computed on a grid
with about half the nodes and interpolated, so the fine grid needs only a few Newton steps.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from cavitybench.numerics.newton import NewtonFailure, NewtonResult, continuation, newton_solve

from .discretisation import Grid, NewtonMatrix, VorticityStreamfunctionFD

__all__ = ["NewtonFailure", "newton", "solve_steady"]


def _row_scale(op: VorticityStreamfunctionFD) -> np.ndarray:
    h2 = op.grid.hx * op.grid.hy
    s = np.where(op.interior, h2, 1.0)
    # Adiabatic-wall T rows carry the (mirrored) Laplacian too.
    s_T = np.where(op.dirichlet_T, 1.0, h2)
    return np.concatenate([s, s, s_T])


class LinearSolver:
    """Factorise-and-solve with the fast ordering and a safe fallback."""

    def __init__(self, n_nodes: int):
        #: the interleaving: unknown i of the factorised system is unknown perm[i] of X
        self.perm = np.arange(3 * n_nodes).reshape(3, n_nodes).T.ravel()
        self.factorisations = 0

    def solve(self, Jp: sp.csc_matrix, F: np.ndarray) -> np.ndarray:
        """J^-1 F, given Jp: J with its rows and columns permuted by :attr:`perm`
        (:class:`NewtonMatrix`)."""
        p = self.perm
        try:
            lu = spla.splu(Jp, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options=dict(SymmetricMode=True))
            self.factorisations += 1
            x = lu.solve(F[p])
            x += lu.solve(F[p] - Jp @ x)  # one step of iterative refinement
            if np.all(np.isfinite(x)):
                out = np.empty_like(x)
                out[p] = x
                return out
        except RuntimeError:
            pass
        self.factorisations += 1
        inverse = np.argsort(p)
        return spla.splu(Jp[inverse][:, inverse].tocsc()).solve(F)


def newton(op: VorticityStreamfunctionFD, X0: np.ndarray, tol: float = 1e-10,
           max_iter: int = 25, linear: LinearSolver | None = None,
           deadline: float | None = None) -> NewtonResult:
    """F(X) = 0 from X0 by :func:`cavitybench.numerics.newton.newton_solve` on the row-scaled system."""
    linear = linear or LinearSolver(op.n)
    scale = _row_scale(op)
    matrix = NewtonMatrix(op, row_scale=scale, perm=linear.perm)
    return newton_solve(lambda X: op.residual(X) * scale,
                        lambda X, F: linear.solve(matrix(X), F), X0, tol, max_iter, deadline)


def interpolate_state(coarse: Grid, Xc: np.ndarray, fine: Grid) -> np.ndarray:
    """Bicubic interpolation of psi, omega, T from one node grid to another."""
    parts = []
    n = coarse.size
    for k in range(3):
        f = Xc[k * n:(k + 1) * n].reshape(coarse.nx, coarse.ny)
        from scipy.interpolate import RectBivariateSpline  # 0.7 s to import: on demand

        spline = RectBivariateSpline(coarse.x, coarse.y, f, kx=3, ky=3, s=0)
        parts.append(spline(fine.x, fine.y).ravel())
    return np.concatenate(parts)


def solve_steady(grid: Grid, ra: float, pr: float, horizontal_walls: str,
                 wall_vorticity: str, tol: float, factor: float, max_iter: int,
                 sequencing_min_nodes: int = 97, deadline: float | None = None,
                 progress=None):
    """Steady solution on ``grid`` at Ra, by continuation (and grid sequencing on fine grids).

    Returns
    -------
    op, NewtonResult, info : the operator at the target Ra, the last Newton result, and a dict
    with ``stages`` (Ra values solved), ``newton_iterations`` (total) and ``factorisations``.
    """
    info = {"stages": [], "newton_iterations": 0, "factorisations": 0, "coarse_grid": None}

    def make(r, g=grid):
        return VorticityStreamfunctionFD(g, r, pr, horizontal_walls, wall_vorticity)

    X = None
    if grid.nx >= sequencing_min_nodes:
        coarse = Grid.square_spacing((grid.nx - 1) // 2 + 1, grid.aspect)
        _, res_c, info_c = solve_steady(coarse, ra, pr, horizontal_walls, wall_vorticity, tol,
                                        factor, max_iter, sequencing_min_nodes, deadline)
        X = interpolate_state(coarse, res_c.x, grid)
        info["coarse_grid"] = coarse.nx
        info["newton_iterations"] += info_c["newton_iterations"]
        info["factorisations"] += info_c["factorisations"]
    linear = LinearSolver(grid.size)
    last = {}

    def stage(r, X_prev):
        op = make(r)
        start = X_prev if X_prev is not None else (X if X is not None
                                                   else op.conduction_state())
        last["op"], last["result"] = op, newton(op, start, tol, max_iter, linear, deadline)
        info["newton_iterations"] += last["result"].iterations
        return last["result"].x

    _, info["stages"] = continuation(stage, ra, factor, on_stage=progress,
                                     start=ra if X is not None else 1e3)
    op, result = last["op"], last["result"]
    info["factorisations"] += linear.factorisations
    return op, result, info
