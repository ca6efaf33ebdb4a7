"""Manufactured solution for the FEM solver's Boussinesq system: observed orders.

u = curl(psi), psi = sin^2(pi x) sin^2(pi y) (divergence free, no slip), p = cos(pi x) cos(pi y),
T = 1 - x + 0.1 sin(pi x) sin(pi y) (conducting walls: T = 1 - x on every wall). The forcing is
computed from the exact fields with 4th-order central differences (error ~1e-11); the discrete
solution must converge in L2 at order 3 for the P2 velocity and temperature.
"""

import numpy as np
import skfem as fem

from cavitybench.numerics.newton import newton_solve
from cavitybench_solvers.fem.discretisation import TaylorHood

RA, PR = 1e3, 0.71
PI = np.pi


def exact(x, y):
    a, da = np.sin(PI * x) ** 2, PI * np.sin(2 * PI * x)
    b, db = np.sin(PI * y) ** 2, PI * np.sin(2 * PI * y)
    u, v = a * db, -da * b
    p = np.cos(PI * x) * np.cos(PI * y)
    T = 1 - x + 0.1 * np.sin(PI * x) * np.sin(PI * y)
    return u, v, p, T


def _d(f, x, y, axis, k=1e-3):
    e = (k, 0.0) if axis == 0 else (0.0, k)

    def fp(s):
        return f(x + s * e[0], y + s * e[1])

    return (-fp(2) + 8 * fp(1) - 8 * fp(-1) + fp(-2)) / (12 * k)


def forcing():
    def comp(i):
        return lambda x, y: exact(x, y)[i]

    def fu(x, y):
        u, v, p, T = exact(x, y)
        out = []
        for i, f in ((0, comp(0)), (1, comp(1))):
            fx, fy = _d(f, x, y, 0), _d(f, x, y, 1)
            lap = _d(lambda a, b: _d(f, a, b, 0), x, y, 0) + _d(lambda a, b: _d(f, a, b, 1), x, y, 1)
            dp = _d(comp(2), x, y, i)
            out.append(u * fx + v * fy - PR * lap + dp - (RA * PR * (T - 0.5) if i == 1 else 0))
        return np.array(out)

    def fT(x, y):
        u, v, p, T = exact(x, y)
        f = comp(3)
        lap = _d(lambda a, b: _d(f, a, b, 0), x, y, 0) + _d(lambda a, b: _d(f, a, b, 1), x, y, 1)
        return u * _d(f, x, y, 0) + v * _d(f, x, y, 1) - lap

    return fu, fT


def l2_errors(n):
    m = TaylorHood(n, RA, PR, horizontal_walls="conducting", grading=0.0, intorder=6,
                   forcing=forcing())
    z = newton_solve(m.reduced_residual, m.newton_update, m.conduction_state(), 1e-12, 20).x
    # a velocity basis of its own: the model keeps only the scalar one's values
    bu = fem.Basis(m.mesh, fem.ElementVector(fem.ElementTriP2()), intorder=6)
    U, TT = bu.interpolate(z[m.iu]), m.bT.interpolate(z[m.iT])

    @fem.Functional
    def err_u(w):
        u, v, _, _ = exact(w.x[0], w.x[1])
        return (w["U"][0] - u) ** 2 + (w["U"][1] - v) ** 2

    @fem.Functional
    def err_T(w):
        return (w["TT"] - exact(w.x[0], w.x[1])[3]) ** 2

    return (np.sqrt(err_u.assemble(bu, U=U)), np.sqrt(err_T.assemble(m.bT, TT=TT)))


def test_taylor_hood_l2_orders():
    e = [l2_errors(n) for n in (4, 8, 16)]
    for k, name in ((0, "velocity"), (1, "temperature")):
        orders = [np.log2(e[i][k] / e[i + 1][k]) for i in range(2)]
        assert 2.7 < orders[-1] < 3.3, (name, orders, e)
