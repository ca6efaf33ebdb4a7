"""A fast solve of the spectral march's implicit system (issue 33), (a_0 B - dt J0) z = r.

About the conduction state the system couples psi and theta only through two first
derivatives (:mod:`.march`, :mod:`.discretisation`):

    a_0 L psi - nu lap^2 psi + dt Ra Pr theta_x = r_psi,    nu = dt Pr,
    -dt psi_y + a_0 theta - dt lap theta        = r_theta,

with L = P2x (x) I + I (x) P2y the clamped Laplacian and lap^2 = P4x (x) I + 2 P2x (x) P2y +
I (x) P4y. Three facts make it cheap, with nothing of the size of the dense LU:

- theta's operator is a Kronecker sum, so it is diagonal in the eigenvectors of the 1-D
  matrices Q2x and Q2y (fast diagonalisation: Lynch, Rice & Thomas 1964, Numer. Math. 6,
  185-199);
- psi's differs from M = a_0 L - nu L^2, diagonal in the eigenvectors of P2x and P2y, by
  P4 - P2^2 in each direction, of rank 4: the clamped interpolant of v'' agrees with v'' at
  the n - 1 interior nodes, so their difference is the interior nodes' polynomial times a
  cubic fixed by v'' and v''' at both ends. The Sherman-Morrison-Woodbury formula (Hager
  1989, SIAM Rev. 31, 221-239) then solves it with two fast solves and a capacitance system
  of 4 (mx + my) unknowns, factorised once;
- the coupling is weak at the march's time steps (of order dt^2 Ra Pr against the blocks),
  so block Gauss-Seidel sweeps on the exact residual converge in a few sweeps. They also
  mend the round-off of the non-normal eigenvector bases (iterative refinement): the answer
  is the dense LU's to about 1e-12 (``tests/test_spectral_march.py``).

Work per solve: O(n^3) for an n x n grid (a few ms at n = 80) against the LU's O(n^4) numbers
read (1.25 GB at n = 80); setup O(n^4).
"""

from __future__ import annotations

import numpy as np

#: Block Gauss-Seidel sweeps at most; the solve stops once a sweep changes the answer by less
#: than CONVERGED (relative, max norm), or by no less than half the sweep before (round-off).
MAX_SWEEPS = 12
CONVERGED = 1e-14


class _Diagonalised:
    """Solves of sum_ij f(lx_i + ly_j) in the eigenvectors of two 1-D matrices Ax, Ay (real
    eigenvalues, as Chebyshev second-derivative matrices with these boundary rows have)."""

    def __init__(self, Ax: np.ndarray, Ay: np.ndarray, symbol):
        lx, self.Vx = _real_eig(Ax)
        ly, self.Vy = _real_eig(Ay)
        self.Vx_inv, self.Vy_inv = np.linalg.inv(self.Vx), np.linalg.inv(self.Vy)
        self.inv_symbol = 1.0 / symbol(lx[:, None] + ly[None, :])

    def solve(self, R: np.ndarray) -> np.ndarray:
        """X with f(Ax, Ay) X = R; R (mx, my) or a stack (k, mx, my)."""
        Y = self.Vx_inv @ R @ self.Vy_inv.T
        return self.Vx @ (Y * self.inv_symbol) @ self.Vy.T


def _real_eig(A: np.ndarray):
    lam, V = np.linalg.eig(A)
    if np.max(np.abs(lam.imag)) > 1e-8 * np.max(np.abs(lam)):
        raise ValueError("a 1-D operator of the implicit system has complex eigenvalues")
    return lam.real, V.real


def _rank4(F: np.ndarray):
    """(U, V) with F = U V^T from the four leading singular triplets (F = P4 - P2^2)."""
    U, s, Vt = np.linalg.svd(F)
    return U[:, :4] * s[:4], Vt[:4].T


class FastImplicit:
    """The solve of (a_0 B - dt J0) z = r on the full (unreduced) system of one model, for
    one a_0 and dt (module docstring). Same interface as the dense LU's use in the march:
    :meth:`solve` of a right-hand side."""

    def __init__(self, model, a0: float, dt: float, ra: float):
        import scipy.linalg as sl  # SciPy loads on first use (start-up: tests/test_startup.py)

        if model.sym.reduced:
            raise ValueError("the fast implicit solve needs the full system (reduced=False)")
        self._lu_solve = sl.lu_solve
        self.mx, self.my = model.mx, model.my
        Px, Py, Qx, Qy = model.Px, model.Py, model.Qx, model.Qy
        self.a0, self.dt, self.nu, self.buoy = a0, dt, dt * model.pr, dt * ra * model.pr
        self.P2x, self.P2y, self.P4x, self.P4y, self.P1y = Px[2], Py[2], Px[4], Py[4], Py[1]
        self.Q1x, self.Q2x, self.Q2y = Qx[1], Qx[2], Qy[2]
        nu = self.nu
        self.M = _Diagonalised(Px[2], Py[2], lambda s: a0 * s - nu * s * s)
        self.theta = _Diagonalised(Qx[2], Qy[2], lambda s: a0 - dt * s)
        self.Ux, self.Vx = _rank4(Px[4] - Px[2] @ Px[2])
        self.Uy, self.Vy = _rank4(Py[4] - Py[2] @ Py[2])
        # the capacitance matrix I - nu V^T M^-1 U, one column per unit small coordinate
        k = 4 * (self.mx + self.my)
        basis = np.stack([self._expand(e) for e in np.eye(k)])
        K = np.stack([self._restrict(X) for X in self.M.solve(basis)], axis=1)
        self._cap = sl.lu_factor(np.eye(k) - nu * K, check_finite=False)

    # psi's low-rank part: A_psi X = M X - nu (Ux (Vx^T X) + (X Vy) Uy^T)
    def _restrict(self, X: np.ndarray) -> np.ndarray:
        return np.concatenate([(self.Vx.T @ X).ravel(), (X @ self.Vy).ravel()])

    def _expand(self, s: np.ndarray) -> np.ndarray:
        n = 4 * self.my
        return self.Ux @ s[:n].reshape(4, self.my) + s[n:].reshape(self.mx, 4) @ self.Uy.T

    def solve_psi(self, R: np.ndarray) -> np.ndarray:
        """X with A_psi X = R (Woodbury: two fast solves and the capacitance system)."""
        Y = self.M.solve(R)
        s = self._lu_solve(self._cap, self._restrict(Y), check_finite=False)
        return Y + self.nu * self.M.solve(self._expand(s))

    def apply(self, psi: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(a_0 B - dt J0) applied to (psi, theta), from the 1-D matrices."""
        P2x, P2y = self.P2x, self.P2y
        lap2 = self.P4x @ psi + 2.0 * P2x @ psi @ P2y.T + psi @ self.P4y.T
        r_psi = (self.a0 * (P2x @ psi + psi @ P2y.T) - self.nu * lap2
                 + self.buoy * (self.Q1x @ theta))
        r_theta = (-self.dt * (psi @ self.P1y.T) + self.a0 * theta
                   - self.dt * (self.Q2x @ theta + theta @ self.Q2y.T))
        return r_psi, r_theta

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """z with (a_0 B - dt J0) z = rhs: block Gauss-Seidel (psi, then theta) on the exact
        residual until a sweep's change is at round-off."""
        shape, n = (self.mx, self.my), self.mx * self.my
        r_psi, r_theta = rhs[:n].reshape(shape), rhs[n:].reshape(shape)
        psi, theta = np.zeros(shape), np.zeros(shape)
        res_psi, res_theta = r_psi, r_theta
        last = np.inf
        for sweep in range(MAX_SWEEPS):
            d_psi = self.solve_psi(res_psi)
            d_theta = self.theta.solve(res_theta + self.dt * (d_psi @ self.P1y.T))
            psi, theta = psi + d_psi, theta + d_theta
            change = max(np.max(np.abs(d_psi)) / max(np.max(np.abs(psi)), 1e-300),
                         np.max(np.abs(d_theta)) / max(np.max(np.abs(theta)), 1e-300))
            # the first sweep's change is the answer itself, the second's nearly so
            if change < CONVERGED or (sweep >= 2 and change >= 0.5 * last):
                break
            last = change
            a_psi, a_theta = self.apply(psi, theta)
            res_psi, res_theta = r_psi - a_psi, r_theta - a_theta
        return np.concatenate([psi.ravel(), theta.ravel()])
