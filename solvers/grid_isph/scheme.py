"""Grid ISPH: the seed's method (Danis, Orhan & Ecder 2013, sections 3-4) as sparse matrices.

Stationary SPH particles on the uniform grid x_i = i dx, walls included (81 x 81: nodes at
i/80). Eulerian equations (10)-(11) with buoyancy +Ra Pr (T - 1/2) e_y. Every operator, mirror
particles included, is a fixed sparse matrix plus a constant vector, built once per resolution
(:mod:`cavitybench.numerics.sph`); a time step is a handful of sparse products and one factorised solve.

Open choices, made here and exposed as options (``GridISPHSolver.options``):

- wall nodes are particles: velocity fixed at 0 (no slip), T fixed on isothermal walls and
  evolved with the energy equation on adiabatic walls, pressure solved for like everywhere;
  mirror particles across the walls carry the rules of :mod:`cavitybench.numerics.sph.ghosts`;
- the PPE (67) is solved on every node; its constant null space is removed reproducibly by a
  bordered system (mean pressure zero, a Lagrange multiplier absorbing the incompatibility);
- the wall Nusselt number is the SPH gradient (32) of T at the wall nodes (with the mirror rule),
  or, as an option, the 2-point finite difference (T_0 - T_1)/dx; the mean is the trapezoidal
  rule over the wall nodes.

Time stepping (63)-(69): u* = u^n + dt (Pr lap u^n - u^n . grad u^n + Ra Pr (T^n - 1/2) e_y);
lap p = div u* / dt; u^{n+1} = u* - dt grad p; T by Heun's method. The steady mode solves the
fixed point of this map directly (Newton), which carries the same dt.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from cavitybench.numerics.march import velocity_scale
from cavitybench.numerics.sph import Box, ParticleOperators, QuinticSpline, make_ghosts
from cavitybench.numerics.sph.ghosts import BOTTOM, LEFT, RIGHT, TOP


@dataclass
class Settings:
    h_ratio: float = 1.0
    laplacian: str = "cleary_monaghan"
    eta: float = 1e-3
    kernel_gradient_correction: bool = False
    wall_nu: str = "corrected_sph_gradient"
    dt_safety: float = 0.5
    pressure_mirror: str = "buoyant_midpoint"


class GridISPH:
    """Operators, time step and residuals of grid ISPH on an N x N node grid of the cavity."""

    def __init__(self, n: int, ra: float, pr: float, horizontal_walls: str = "adiabatic",
                 settings: Settings | None = None, aspect: float = 1.0,
                 wall_temperature=None):
        self.s = s = settings or Settings()
        self.N = n
        self.dx = 1.0 / (n - 1)
        self.ny = max(3, int(round((n - 1) * aspect)) + 1)
        self.aspect = aspect
        self.ra, self.pr = float(ra), float(pr)
        x = np.linspace(0, 1, n)
        y = np.linspace(0, aspect, self.ny)
        self.x, self.y = x, y
        X, Y = np.meshgrid(x, y, indexing="ij")
        self.pos = np.column_stack([X.ravel(), Y.ravel()])
        self.n = self.pos.shape[0]
        tol = 1e-12
        px, py = self.pos[:, 0], self.pos[:, 1]
        self.hot = np.abs(px) < tol
        self.cold = np.abs(px - 1) < tol
        self.bottom = (np.abs(py) < tol) & ~(self.hot | self.cold)
        self.top = (np.abs(py - aspect) < tol) & ~(self.hot | self.cold)
        self.wall = self.hot | self.cold | self.bottom | self.top
        self.fluid = ~self.wall
        self.kernel = QuinticSpline(s.h_ratio * self.dx)
        box = Box(0.0, 1.0, 0.0, aspect)
        self.ghosts = make_ghosts(self.pos, box, self.kernel.support)
        self.ops = ParticleOperators(self.pos, np.full(self.n, self.dx * self.dx), self.kernel,
                                     self.ghosts, laplacian=s.laplacian, eta=s.eta,
                                     kernel_gradient_correction=s.kernel_gradient_correction)
        self.box = box
        #: what the cavity's models at every Ra share (at_ra copies the reference)
        self.shared = {}
        self._build(horizontal_walls, wall_temperature)

    # ------------------------------------------------------------------ operators
    def _build(self, horizontal_walls, wall_temperature=None):
        g, ops = self.ghosts, self.ops
        vel = g.velocity_map()
        if wall_temperature is not None:
            # test-only configuration: T = wall_temperature(x, y) imposed on every wall
            tw = {w: wall_temperature for w in (LEFT, RIGHT, BOTTOM, TOP)}
            self.dirichlet = self.wall.copy()
            self.T_wall = np.where(self.wall, wall_temperature(self.pos[:, 0], self.pos[:, 1]),
                                   0.0)
        elif horizontal_walls == "adiabatic":
            tw = {LEFT: 1.0, RIGHT: 0.0, BOTTOM: None, TOP: None}
            self.dirichlet = self.hot | self.cold
            self.T_wall = np.where(self.hot, 1.0, 0.0)
        else:
            tw = {LEFT: 1.0, RIGHT: 0.0, BOTTOM: lambda xx, yy: 1.0 - xx,
                  TOP: lambda xx, yy: 1.0 - xx}
            self.dirichlet = self.wall.copy()
            self.T_wall = np.where(self.wall, 1.0 - self.pos[:, 0], 0.0)
        self.T_evolves = ~self.dirichlet
        tmap = g.temperature_map(tw, self.box)
        self._tmap = tmap
        self.Gx_u, _, _ = ops.with_mirror(ops.Gx_raw, vel)
        self.Gy_u, _, _ = ops.with_mirror(ops.Gy_raw, vel)
        self.L_u, _, _ = ops.with_mirror(ops.L_raw, vel)
        self.Gx_T, self.bx_T, _ = ops.with_mirror(ops.Gx_raw, tmap)
        self.Gy_T, self.by_T, _ = ops.with_mirror(ops.Gy_raw, tmap)
        self.L_T, self.bL_T, _ = ops.with_mirror(ops.L_raw, tmap)
        self._build_pressure()

    def _build_pressure(self):
        """The pressure operators: their mirror rule carries the buoyancy Ra Pr."""
        g, ops, tmap = self.ghosts, self.ops, self._tmap
        if self.s.pressure_mirror == "buoyant_midpoint":
            pmap = g.pressure_map(self.ra * self.pr, tmap)
        elif self.s.pressure_mirror == "buoyant_source":
            pmap = g.pressure_map(self.ra * self.pr)
        else:  # plain Neumann copy: drops the buoyancy term (for ablation and tests)
            pmap = g.pressure_map(0.0)
        self.Gx_p, self.bx_p, self.Gx_pT = ops.with_mirror(ops.Gx_raw, pmap)
        self.Gy_p, self.by_p, self.Gy_pT = ops.with_mirror(ops.Gy_raw, pmap)
        self.L_p, self.bL_p, self.L_pT = ops.with_mirror(ops.L_raw, pmap)
        n = self.n
        ones = np.ones((n, 1))
        # Bordered PPE: [L_p 1; 1^T 0] [p; lambda] = [rhs; 0] (mean pressure zero).
        self.ppe_matrix = sp.bmat([[self.L_p, sp.csr_matrix(ones)],
                                   [sp.csr_matrix(ones.T), None]], format="csc")
        self._ppe_lu = None

    def at_ra(self, ra: float) -> "GridISPH":
        """The same cavity at another Ra: the particles, mirrors and every operator that does
        not depend on Ra are shared, the pressure operators rebuilt. The same operators as a
        new GridISPH(n, ra, ...) builds, at a fraction of its cost (a continuation stage's
        setup on a small grid)."""
        other = copy.copy(self)
        other.ra = float(ra)
        other.__dict__.pop("_p_prev", None)  # an iterative PPE's start: this model's own
        other._build_pressure()
        return other

    # ------------------------------------------------------------------ time step
    def laplacian_lambda_max(self) -> float:
        """Largest |eigenvalue| of the SPH Laplacian with velocity mirrors (about 3.8/dx^2)."""
        v0 = np.ones(self.n)
        ev = spla.eigs(self.L_u, k=1, which="LM", v0=v0, return_eigenvectors=False, tol=1e-3)
        return float(np.abs(ev[0]))

    def velocity_scale(self) -> float:
        """:func:`cavitybench.numerics.march.velocity_scale` of the run."""
        return velocity_scale(self.ra, self.pr)

    def time_step(self) -> tuple[float, dict]:
        """dt from every stability limit of the explicit scheme, times the safety factor.

        Limits: forward-Euler viscous term dt <= 2 / (Pr lambda_max); Heun's method on the heat
        equation dt <= 2 / lambda_max; forward Euler with centred advection dt <= 2 Pr / U^2 and
        its thermal counterpart dt <= 2 / U^2; the convective CFL dt <= dx / U.
        """
        lam = self.laplacian_lambda_max()
        U = self.velocity_scale()
        limits = {
            "viscous": 2.0 / (self.pr * lam),
            "thermal": 2.0 / lam,
            "advective_momentum": 2.0 * self.pr / U**2,
            "advective_thermal": 2.0 / U**2,
            "cfl": self.dx / U,
        }
        dt = self.s.dt_safety * min(limits.values())
        return dt, {"lambda_max": lam, "velocity_scale": U, "limits": limits,
                    "limiting": min(limits, key=limits.get)}

    # ------------------------------------------------------------------ pieces of the scheme
    def momentum_rate(self, u, v, T, buoyancy: bool = True):
        """F = Pr lap u - u . grad u (+ Ra Pr (T - 1/2) e_y), zero on wall nodes."""
        ux, uy = self.Gx_u @ u, self.Gy_u @ u
        vx, vy = self.Gx_u @ v, self.Gy_u @ v
        fu = self.pr * (self.L_u @ u) - (u * ux + v * uy)
        fv = self.pr * (self.L_u @ v) - (u * vx + v * vy)
        if buoyancy:
            fv = fv + self.ra * self.pr * (T - 0.5)
        return np.where(self.fluid, fu, 0.0), np.where(self.fluid, fv, 0.0)

    def buoyancy_divergence(self, T):
        """div f = Ra Pr dT/dy with the temperature mirror (f = Ra Pr (T - 1/2) e_y)."""
        return self.ra * self.pr * (self.Gy_T @ T + self.by_T)

    def pressure_gradient(self, p, T):
        gx = self.Gx_p @ p + self.Gx_pT @ T + self.bx_p
        gy = self.Gy_p @ p + self.Gy_pT @ T + self.by_p
        return gx, gy

    def divergence(self, u, v):
        return self.Gx_u @ u + self.Gy_u @ v

    def thermal_rate(self, T, u, v):
        Tx = self.Gx_T @ T + self.bx_T
        Ty = self.Gy_T @ T + self.by_T
        R = self.L_T @ T + self.bL_T - (u * Tx + v * Ty)
        return np.where(self.T_evolves, R, 0.0)

    def solve_ppe(self, rhs, method="direct", tol=1e-10):
        """L_p p = rhs (with the bordered mean-zero constraint). Returns p, iterations."""
        b = np.concatenate([rhs, [0.0]])
        if method == "direct":
            if self._ppe_lu is None:
                # minimum degree on A + A^T with a small pivot threshold: 1/3 less fill than
                # COLAMD on this nearly structurally symmetric matrix, same accuracy
                self._ppe_lu = spla.splu(self.ppe_matrix, permc_spec="MMD_AT_PLUS_A",
                                         diag_pivot_thresh=0.01,
                                         options=dict(SymmetricMode=True))
            return self._ppe_lu.solve(b)[:-1], 0
        if self._ppe_lu is None:
            self._ppe_lu = spla.spilu(self.ppe_matrix, drop_tol=1e-5, fill_factor=20)
        M = spla.LinearOperator(self.ppe_matrix.shape, self._ppe_lu.solve)
        x0 = getattr(self, "_p_prev", None)
        count = [0]

        def cb(_):
            count[0] += 1
        sol, info = spla.bicgstab(self.ppe_matrix, b, x0=x0, rtol=tol, atol=0.0, M=M,
                                  maxiter=2000, callback=cb)
        if info != 0:
            raise FloatingPointError(f"BiCGSTAB did not converge (info {info})")
        self._p_prev = sol
        return sol[:-1], count[0]

    def step(self, u, v, T, dt, ppe="direct", ppe_tol=1e-10):
        """One step of (63)-(69): predictor, PPE, correction, Heun for T."""
        # Predictor (65) split in two: the viscous-advective part u_v* obeys the no-slip
        # mirror; the buoyancy part dt f is not a no-slip field (hydrostatics holds it at the
        # walls), so its divergence is taken with the temperature mirror, consistent with the
        # buoyant pressure mirror. div u* = div u_v* + dt div f, as in (67).
        fu, fv = self.momentum_rate(u, v, T, buoyancy=False)
        us, vs = u + dt * fu, v + dt * fv
        rhs = (self.divergence(us, vs) / dt + self.buoyancy_divergence(T)
               - self.L_pT @ T - self.bL_p)
        p, its = self.solve_ppe(rhs, ppe, ppe_tol)
        gx, gy = self.pressure_gradient(p, T)
        fb = self.ra * self.pr * (T - 0.5)
        u1 = np.where(self.fluid, us - dt * gx, 0.0)
        v1 = np.where(self.fluid, vs + dt * (fb - gy), 0.0)
        R0 = self.thermal_rate(T, u, v)
        Tt = T + dt * R0
        T1 = T + 0.5 * dt * (R0 + self.thermal_rate(Tt, u1, v1))
        return u1, v1, T1, p, its

    def initial_state(self):
        """The seed's initial state: rest, T = 1 - x (T = T_wall on isothermal walls)."""
        T = np.where(self.dirichlet, self.T_wall, 1.0 - self.pos[:, 0])
        z = np.zeros(self.n)
        return z.copy(), z.copy(), T

    # ------------------------------------------------------------------ outputs
    def wall_nusselt(self, T, method: str | None = None):
        """Local Nu on the hot and cold walls (at the wall nodes, y increasing).

        ``sph_gradient``: -dT/dx from eq. (32) with the mirror rule; on the lattice it carries
        the factor L_11 = sum_j V_j (x_j - x_i) dW/dx_i (1 + 8e-4 at h = dx), so conduction
        gives Nu = L_11, not 1. ``corrected_sph_gradient``: the same with the kernel-gradient
        correction (58)-(59), exact for linear T. ``finite_difference``: (T_0 - T_1)/dx, second
        order because T_xx = 0 on an isothermal no-slip wall.
        """
        method = method or self.s.wall_nu
        if method in ("sph_gradient", "corrected_sph_gradient"):
            if method == "sph_gradient" or self.s.kernel_gradient_correction:
                Gx, bx = self.Gx_T, self.bx_T
            else:
                Gx, bx = self._corrected_wall_gradient()
            Tx = Gx @ T + bx
            hot, cold = -Tx[self.hot], -Tx[self.cold]
        else:
            T2 = T.reshape(self.N, self.ny)
            hot = (T2[0] - T2[1]) / self.dx
            cold = (T2[-2] - T2[-1]) / self.dx
        return hot, cold

    def _corrected_wall_gradient(self):
        if getattr(self, "_cwg", None) is None:
            ops = ParticleOperators(self.pos, np.full(self.n, self.dx * self.dx), self.kernel,
                                    self.ghosts, laplacian=self.s.laplacian, eta=self.s.eta,
                                    kernel_gradient_correction=True)
            Gx, bx, _ = ops.with_mirror(ops.Gx_raw, self._tmap)
            self._cwg = (Gx, bx)
        return self._cwg

    def heat_flux_x(self, u, T):
        return u * T - (self.Gx_T @ T + self.bx_T)
