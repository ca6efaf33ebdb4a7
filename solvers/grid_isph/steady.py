"""The steady state of the marched grid-ISPH scheme, solved directly by Newton's method.

At a fixed point of (63)-(69) with time step dt (u^{n+1} = u^n = u, T^{n+1} = T^n = T):

    F(u, T) - G(p, T) = 0                           on fluid nodes (u = 0 on wall nodes)
    D u - dt [L p + L_T T + b_L + lambda - D M_f G(p, T)] = 0    on every node
    sum(p) = 0                                       (the bordered null-space constraint)
    R(T, u) = 0                                      on nodes where T evolves

where G(p, T) is the pressure gradient with the buoyant mirror rule, M_f the fluid mask and
lambda the multiplier of the bordered PPE. The approximate projection (the SPH Laplacian L is
not D G) makes the marched steady state depend on dt, and this system carries that same dt, so
it reproduces the time march's steady state. Continuation in Ra as in the FD solver.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .scheme import GridISPH


class NewtonFailure(RuntimeError):
    pass


def _diag(a):
    return sp.diags(a, format="csr")


class SteadySystem:
    def __init__(self, model: GridISPH, dt: float):
        self.m, self.dt = model, dt
        n = model.n
        self.n = n
        self.fluid = model.fluid.astype(float)
        Mf = _diag(self.fluid)
        self.D = sp.hstack([model.Gx_u, model.Gy_u], format="csr")
        # Linear parts of the continuity rows: -dt (L_p - D Mf G_p) p, -dt (L_pT - D Mf G_pT) T
        DMG_p = model.Gx_u @ Mf @ model.Gx_p + model.Gy_u @ Mf @ model.Gy_p
        DMG_T = model.Gx_u @ Mf @ model.Gx_pT + model.Gy_u @ Mf @ model.Gy_pT
        self.C_p = (-dt * (model.L_p - DMG_p)).tocsr()
        # buoyancy split of the predictor (see GridISPH.step): + D_y M_f f - div_T f
        b = model.ra * model.pr
        B_T = b * (model.Gy_u @ Mf) - b * model.Gy_T
        self.C_T = (-dt * (model.L_pT - DMG_T + B_T)).tocsr()
        self.c0 = -dt * (model.bL_p - (model.Gx_u @ (self.fluid * model.bx_p)
                                       + model.Gy_u @ (self.fluid * model.by_p))
                         - 0.5 * b * (model.Gy_u @ self.fluid) - b * model.by_T)
        self.sizes = (n, n, n, 1, n)

    def split(self, z):
        n = self.n
        return z[:n], z[n:2 * n], z[2 * n:3 * n], z[3 * n], z[3 * n + 1:]

    def join(self, u, v, p, lam, T):
        return np.concatenate([u, v, p, [lam], T])

    def residual(self, z):
        m = self.m
        u, v, p, lam, T = self.split(z)
        fu, fv = m.momentum_rate(u, v, T)
        gx, gy = m.pressure_gradient(p, T)
        ru = np.where(m.fluid, fu - gx, u)
        rv = np.where(m.fluid, fv - gy, v)
        rp = self.D @ np.concatenate([u, v]) + self.C_p @ p + self.C_T @ T + self.c0 - self.dt * lam
        rl = np.array([p.sum()])
        rT = np.where(m.T_evolves, m.thermal_rate(T, u, v), T - m.T_wall)
        return np.concatenate([ru, rv, rp, rl, rT])

    def jacobian(self, z):
        m = self.m
        u, v, p, lam, T = self.split(z)
        n = self.n
        f, w = self.fluid, 1.0 - self.fluid
        Gx, Gy, L = m.Gx_u, m.Gy_u, m.L_u
        ux, uy, vx, vy = Gx @ u, Gy @ u, Gx @ v, Gy @ v
        conv = _diag(u) @ Gx + _diag(v) @ Gy
        Fuu = m.pr * L - _diag(ux) - conv
        Fuv = -_diag(uy)
        Fvu = -_diag(vx)
        Fvv = m.pr * L - _diag(vy) - conv
        Mf, Mw = _diag(f), _diag(w)
        J_uu = Mf @ Fuu + Mw
        J_uv = Mf @ Fuv
        J_up = -(Mf @ m.Gx_p)
        J_uT = -(Mf @ m.Gx_pT)
        J_vu = Mf @ Fvu
        J_vv = Mf @ Fvv + Mw
        J_vp = -(Mf @ m.Gy_p)
        J_vT = Mf @ (m.ra * m.pr * sp.identity(n) - m.Gy_pT)
        Tx = m.Gx_T @ T + m.bx_T
        Ty = m.Gy_T @ T + m.by_T
        Me, Md = _diag(m.T_evolves.astype(float)), _diag(m.dirichlet.astype(float))
        J_Tu = -(Me @ _diag(Tx))
        J_Tv = -(Me @ _diag(Ty))
        J_TT = Me @ (m.L_T - _diag(u) @ m.Gx_T - _diag(v) @ m.Gy_T) + Md
        ones = sp.csr_matrix(np.ones((1, n)))
        col = sp.csr_matrix(-self.dt * np.ones((n, 1)))
        return sp.bmat([
            [J_uu, J_uv, J_up, None, J_uT],
            [J_vu, J_vv, J_vp, None, J_vT],
            [self.D[:, :n], self.D[:, n:], self.C_p, col, self.C_T],
            [None, None, ones, None, None],
            [J_Tu, J_Tv, None, None, J_TT],
        ], format="csc")


def newton(system: SteadySystem, z0, tol=1e-10, max_iter=25, deadline=None):
    z = z0.copy()
    F = system.residual(z)
    r0 = r = float(np.max(np.abs(F)))
    for it in range(1, max_iter + 1):
        if deadline is not None and time.perf_counter() > deadline:
            raise NewtonFailure("timeout")
        J = system.jacobian(z)
        dz = spla.splu(J).solve(F)
        if not np.all(np.isfinite(dz)):
            raise NewtonFailure("non-finite Newton step")
        lam = 1.0
        while True:
            z_new = z - lam * dz
            F_new = system.residual(z_new)
            r_new = float(np.max(np.abs(F_new)))
            if np.isfinite(r_new) and (r_new < r or lam < 1 / 16 or r < 1e-12):
                break
            lam /= 2
        if not np.isfinite(r_new):
            raise NewtonFailure("non-finite residual")
        z, F, r = z_new, F_new, r_new
        step = lam * float(np.max(np.abs(dz)))
        if step <= tol * max(float(np.max(np.abs(z))), 1.0) and r <= tol * max(r0, 1.0):
            return z, it, r
        if it >= 6 and r > 1e3 * r0:
            raise NewtonFailure(f"Newton diverging (residual {r:.3e})")
    raise NewtonFailure(f"no convergence in {max_iter} Newton iterations (residual {r:.3e})")


def solve_steady(make_model, ra, dt, tol, factor, max_iter, deadline=None, progress=None):
    """Continuation from Ra = 1e3 (or the target if lower), dt fixed (the target's)."""
    if ra <= 1e3:
        schedule = [ra]
    else:
        k = max(1, math.ceil(math.log(ra / 1e3) / math.log(factor) - 1e-9))
        schedule = list(1e3 * (ra / 1e3) ** (np.arange(k + 1) / k))
    z, prev, total = None, None, 0
    todo = list(schedule)
    while todo:
        r = todo[0]
        model = make_model(r)
        system = SteadySystem(model, dt)
        if z is None:
            u, v, T = model.initial_state()
            z = system.join(u, v, np.zeros(model.n), 0.0, T)
        try:
            z_new, its, res = newton(system, z, tol, max_iter, deadline)
        except NewtonFailure as exc:
            if str(exc) == "timeout" or prev is None:
                raise NewtonFailure(f"{exc} at Ra = {r:.4g}") if str(exc) != "timeout" else exc
            mid = math.sqrt(r * prev)
            if mid / prev < 1.02:
                raise NewtonFailure(f"continuation stall at Ra = {prev:.4g}: {exc}") from None
            todo.insert(0, mid)
            continue
        z, prev = z_new, r
        total += its
        todo.pop(0)
        if progress is not None:
            progress(r)
    return model, system, z, total, res
