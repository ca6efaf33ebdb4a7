"""The pressure Poisson equation of a Lagrangian ISPH step and its reused preconditioner.

The PPE matrix changes every step, but little: it is assembled from the pairs straight into
CSR (:func:`cavitybench.numerics.sph.pairsum.negative_laplacian_matrix`), pinned at one
particle (p = 0 there; symmetric positive definite), and solved by CG from the previous
pressure, preconditioned by the LU factors or the AMG hierarchy (pyamg) of a recent matrix,
rebuilt every few steps or as soon as CG needs too many iterations on it.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse.linalg as spla

from cavitybench.numerics.sph.pairsum import difference_sum, negative_laplacian_matrix


class PressureSolve:
    """The PPE part of :class:`~.scheme.LagrangianISPH` (a mixin: it uses the model's
    particles, settings ``s``, timings and the preconditioner fields it keeps)."""

    def _solve_ppe(self, st, rhs_L, T):
        """lap p = rhs with the ghost rule; pinned at one particle. Returns p."""
        t0 = time.perf_counter()
        off = self._pressure_offset(st, T)
        zero = np.zeros(self.n)
        s_off = difference_sum(st.indptr, st.j, st.wL, np.concatenate([zero, off]), zero)
        M = negative_laplacian_matrix(st.indptr, st.j, st.wL, st.column, self.pin)
        b = s_off - rhs_L
        # M is symmetric with the constants as null space: the system is solvable only for
        # b orthogonal to them. The discrete divergence does not sum to zero exactly; the
        # incompatibility is spread uniformly (what a Lagrange multiplier on the mean does),
        # not left to the pinned particle, where it would act as a point source.
        b -= b.mean()
        b[self.pin] = 0.0
        t1 = time.perf_counter()
        self.timings.assembly += t1 - t0
        prec = self._preconditioner(M)
        count = [0]

        def cb(_):
            count[0] += 1

        x0 = self.p - self.p[self.pin]
        p, info = spla.cg(M, b, x0=x0, rtol=self.s.ppe_tol, atol=0.0, M=prec, maxiter=2000,
                          callback=cb)
        if info != 0 or not np.all(np.isfinite(p)):
            raise FloatingPointError(f"PPE: CG did not converge (info {info})")
        if self._prec_iterations is None:
            self._prec_iterations = count[0]
        elif count[0] > self._stale_after():
            self._prec = None  # the reused preconditioner has gone stale: rebuild next step
        self.timings.ppe += time.perf_counter() - t1
        self.timings.ppe_iterations += count[0]
        return p, off

    #: Particles up to which ``ppe_preconditioner = "auto"`` takes the LU factors (measured:
    #: at 40^2 and Ra = 1e6, 9.0 ms a step against AMG's 16; at 80^2 41 against 44 ms; the
    #: LU's fill grows faster than AMG's work beyond).
    LU_UP_TO = 6400

    def preconditioner_kind(self) -> str:
        kind = self.s.ppe_preconditioner
        if kind == "auto":
            return "lu" if self.n <= self.LU_UP_TO else "amg"
        return kind

    def _stale_after(self) -> int:
        """CG iterations beyond which a reused preconditioner is rebuilt early: twice its
        fresh count plus 5 for AMG; for LU factors, whose fresh count is 1 or 2 and rises
        steadily as the particles move, 40 (where they no longer save the factorisation)."""
        return 40 if self.preconditioner_kind() == "lu" else 2 * self._prec_iterations + 5

    def _preconditioner(self, M):
        kind = self.preconditioner_kind()
        if kind == "jacobi":
            d = 1.0 / M.diagonal()
            return spla.LinearOperator(M.shape, lambda x: d * x)
        if kind == "none":
            return None
        reuse = self.s.lu_reuse if kind == "lu" else self.s.amg_reuse
        if self._prec is None or self._prec_age >= reuse:
            # a copy: pyamg sorts the column indices of M in place, and a hierarchy built
            # from the sorted matrix differs in round-off from one built from M as assembled
            self._prec_matrix = M.copy() if kind == "amg" else M
            self._prec_rng = np.random.get_state()
            self._prec = self._build_preconditioner(M, kind)
            self._prec_age = 0
            self._prec_iterations = None
            self.timings.preconditioner_setups += 1
        self._prec_age += 1
        return self._prec

    @staticmethod
    def _build_preconditioner(M, kind: str):
        if kind == "lu":
            # the sparse LU of a recent PPE matrix: the particles move little in a few
            # steps, so CG converges in a few iterations on it, each two triangular solves
            # in C (AMG's V-cycles are Python at this size); M is symmetric positive
            # definite once pinned: diagonal pivots, a symmetric ordering
            lu = spla.splu(M.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
            return spla.LinearOperator(M.shape, lu.solve)
        import pyamg  # only above the LU size

        return pyamg.smoothed_aggregation_solver(
            M, symmetry="hermitian", max_coarse=200).aspreconditioner()
