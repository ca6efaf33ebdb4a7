"""Time stepping of the spectral discretisation (issue 33): semi-implicit backward
differentiation, SBDF1-3 (Ascher, Ruuth & Wetton 1995, SIAM J. Numer. Anal. 32, 797), the
linear part implicit (its solver set up once), the advection explicit by extrapolation.

The dynamics of :mod:`.discretisation` are B dz/dt = R(z): the vorticity equation on the psi
rows (d/dt lap psi = R_psi, B the clamped Laplacian there) and the heat equation on the T rows
(B the identity). R is quadratic, R(z) = J0 z + E(z), with J0 the Jacobian about conduction
(the viscous and diffusive terms, the buoyancy, the advection of the base temperature 1 - x)
and E the rest: the buoyancy of the base state Ra Pr on the psi rows and the advection of
the vorticity and of theta. SBDFk takes

    (a_0 B - dt J0) z^{n+1} = -B sum_{j=1..k} a_j z^{n+1-j} + dt sum_{j=1..k} b_j E(z^{n+1-j})
                              + dt F(t^{n+1})

with (a_0; a_j; b_j) = (1; -1; 1), (3/2; -2, 1/2; 2, -1) and (11/6; -3, 3/2, -1/3; 3, -3, 1),
and F an optional forcing (a manufactured solution's). The first steps of an order-k march
take the orders 1, ..., k - 1, each with its own factorisation, so the march starts from its
initial state alone. Global error: O(dt^k) from a history given exactly (``tests/
test_spectral_march.py`` measures the orders on a manufactured solution), O(dt^2) at most from
the first-order start.

The march runs on the full system (no centro-symmetric reduction): a limit cycle past the
onset need not keep the steady state's symmetry. The implicit system is solved by
:class:`.implicit.FastImplicit` (fast diagonalisation with a rank-4 correction per direction:
a few ms a step at degree 80), or by the dense LU of the whole matrix (``implicit = "lu"``:
1.25 GB of factors at degree 80, about a second a step); both give the same answer to round-off.
"""

from __future__ import annotations

from functools import partial

import numpy as np

#: The solves of the implicit system (:class:`SpectralMarch`).
IMPLICIT = ("fast", "lu")

#: (a_0, (a_1..a_k), (b_1..b_k)) of SBDF1-3.
SBDF = {1: (1.0, (-1.0,), (1.0,)),
        2: (1.5, (-2.0, 0.5), (2.0, -1.0)),
        3: (11.0 / 6.0, (-3.0, 1.5, -1.0 / 3.0), (3.0, -3.0, 1.0))}


class SpectralMarch:
    """SBDF time steps of one model at one Ra and time step.

    Parameters
    ----------
    model : StreamfunctionTemperature
        Built with ``reduced=False``.
    ra, dt : float
    order : int
        1, 2 or 3.
    forcing : callable, optional
        F(t), added to the right-hand side implicitly (at the new time level).
    implicit : {"fast", "lu"}
        How the implicit system is solved (module docstring).
    """

    def __init__(self, model, ra: float, dt: float, order: int = 3, forcing=None,
                 implicit: str = "fast"):
        if model.sym.reduced:
            raise ValueError("the march needs the full system (reduced=False)")
        if order not in SBDF:
            raise ValueError(f"order must be one of {sorted(SBDF)}, got {order}")
        if implicit not in IMPLICIT:
            raise ValueError(f"implicit must be one of {list(IMPLICIT)}, got {implicit!r}")
        self.model, self.ra, self.dt, self.order, self.forcing = model, ra, dt, order, forcing
        self.implicit = implicit
        import scipy.linalg  # SciPy loads on first use (start-up: tests/test_startup.py)

        self._linalg = scipy.linalg
        self.B = model.mass()
        self._J0 = None
        self._solvers = {}
        self.t = 0.0
        self.steps = 0
        self._z: list = []  # newest first
        self._e: list = []

    def start(self, z0: np.ndarray, t0: float = 0.0, history=None) -> None:
        """Begin at ``z0`` at ``t0``; ``history`` (optional): the states at t0 - dt, t0 - 2 dt,
        ... newest first, so that the first steps take the full order (a manufactured
        solution's exact past)."""
        self.t, self.steps = float(t0), 0
        self._z = [np.array(z0, float)] + [np.array(h, float) for h in (history or ())]
        self._z = self._z[:self.order]
        self._e = [self.explicit(z) for z in self._z]

    @property
    def z(self) -> np.ndarray:
        return self._z[0]

    @property
    def J0(self) -> np.ndarray:
        """The Jacobian about conduction, dense (built when first asked for: the fast solve
        never needs it)."""
        if self._J0 is None:
            self._J0 = self.model.jacobian(self.model.conduction_state(), self.ra)
        return self._J0

    def explicit(self, z: np.ndarray) -> np.ndarray:
        """E(z) = R(z) - J0 z, from the derivatives (no dense product): Ra Pr on the psi rows,
        and the advection of the vorticity and of theta."""
        m = self.model
        psi, theta = m.split(z)
        d = m.derivatives(psi, theta)
        e_psi = -d["psi_y"] * d["lap_psi_x"] + d["psi_x"] * d["lap_psi_y"] + self.ra * m.pr
        theta_x = d["T_x"] + 1.0  # the base 1 - x: its advection is in J0
        e_T = -d["psi_y"] * theta_x + d["psi_x"] * d["T_y"]
        return np.concatenate([e_psi.ravel(), e_T.ravel()])

    def _solver(self, k: int):
        """rhs -> (a_0 B - dt J0)^-1 rhs for the order-k step, set up on first use."""
        if k not in self._solvers:
            if self.implicit == "fast":
                from .implicit import FastImplicit

                self._solvers[k] = FastImplicit(self.model, SBDF[k][0], self.dt, self.ra).solve
            else:
                A = np.asfortranarray(SBDF[k][0] * self.B.toarray() - self.dt * self.J0)
                lu = self._linalg.lu_factor(A, overwrite_a=True, check_finite=False)
                self._solvers[k] = partial(self._linalg.lu_solve, lu, check_finite=False)
        return self._solvers[k]

    def step(self) -> np.ndarray:
        """One step; returns the new state."""
        k = min(self.order, len(self._z))
        _, a, b = SBDF[k]
        dt = self.dt
        past = sum(aj * zj for aj, zj in zip(a, self._z))
        rhs = -(self.B @ past) + dt * sum(bj * ej for bj, ej in zip(b, self._e))
        t_new = self.t + dt
        if self.forcing is not None:
            rhs = rhs + dt * self.forcing(t_new)
        z = self._solver(k)(rhs)
        self._z = [z] + self._z[:self.order - 1]
        self._e = [self.explicit(z)] + self._e[:self.order - 1]
        self.t, self.steps = t_new, self.steps + 1
        # the lower orders' factors are not needed once the history is full
        if len(self._z) == self.order:
            for j in [j for j in self._solvers if j != self.order]:
                del self._solvers[j]
        return z


def wall_means(model):
    """Functions z -> (Nu_hot, Nu_cold), the wall means of -dT/dx by Clenshaw-Curtis in y
    (as :func:`.fields.wall_nusselt`), as two dot products with theta."""
    from . import chebyshev as cheb

    wy = cheb.clenshaw_curtis_weights(model.ny) / 2.0  # mean over [0, A]
    ty = model.T_y_all[0].T @ wy  # theta at every y node, weighted
    dx = model.T_x_all[1]  # d theta / dx at every x node
    hot = np.outer(dx[0], ty).ravel()
    cold = np.outer(dx[-1], ty).ravel()
    n = model.M

    def means(z):
        theta = z[n:]
        return 1.0 - float(hot @ theta), 1.0 - float(cold @ theta)
    return means
