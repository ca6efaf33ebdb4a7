"""Taylor-Hood P2/P1 velocity-pressure with P2 temperature on a graded triangular mesh.

Weak form of the scene's equations (Boussinesq, buoyancy +Ra Pr (T - 1/2) e_y), for test
functions (v, q, s)::

    R_u = ((u . grad) u, v) + Pr (grad u, grad v) - (p, div v) - Ra Pr (T - 1/2, v_y)
    R_p = -(q, div u)
    R_T = (u . grad T, s) + (grad T, grad s)

Dirichlet conditions: u = 0 on every wall, T = 1 at x = 0 and 0 at x = 1 (and T = 1 - x on
conducting horizontal walls); the pressure is pinned at one vertex. The mesh is the tensor
product of x_i = (1 - g) s_i + g (1 - cos(pi s_i)) / 2, s_i = i / n (cosine clustering towards
the walls with grading g in [0, 1]), each rectangle split into two triangles.

Nusselt numbers are the variationally consistent fluxes: the *unreduced* energy residual R_T,
assembled without the Dirichlet rows, summed over the hot-wall temperature DOFs, equals
int_hot dT/dn ds = Nu_hot H (the energy equation tested with the P2 function that is 1 on the hot
wall); likewise -sum over the cold wall is Nu_cold H. Local Nu(y) is the L2 projection of that
residual onto the P2 trace on the wall.
"""

from __future__ import annotations

import copy

import numpy as np
import scipy.sparse as sp
import skfem as fem
from skfem.helpers import ddot, div, dot, grad

from cavitybench.api import consistent_wall_nusselt
from cavitybench.numerics.meshes import graded_points
from cavitybench.numerics.newton import ReusedFactorisation
from cavitybench.numerics.sparse_lu import SymmetricOrderLU, grid_nested_dissection

from .assembly import PatternAssembly


def _conv(gradU, U):
    """(U . grad) U for a vector field: sum_j U_j d U_i / d x_j."""
    return np.einsum("ij...,j...->i...", gradU, U)


@fem.BilinearForm
def _jacobian(u, p, T, v, q, s, w):
    """The whole Jacobian in one form (reference for the split assembly; tests)."""
    U, TT = w["U"], w["TT"]
    pr, b = w["pr"], w["b"]
    return (dot(_conv(grad(u), U) + _conv(grad(U), u), v) + pr * ddot(grad(u), grad(v))
            - p * div(v) - b * T * v[1] - q * div(u)
            + (dot(u, grad(TT)) + dot(U, grad(T))) * s + dot(grad(T), grad(s)))


@fem.LinearForm
def _residual(v, q, s, w):
    """The whole residual in one form (reference for the split assembly; tests)."""
    U, P, TT = w["U"], w["P"], w["TT"]
    pr, b = w["pr"], w["b"]
    return (dot(_conv(grad(U), U), v) + pr * ddot(grad(U), grad(v)) - P * div(v)
            - b * (TT - 0.5) * v[1] - q * div(U)
            + dot(U, grad(TT)) * s + dot(grad(TT), grad(s)))


# The buoyancy coupling is assembled once per mesh; the linear part K (Stokes with viscosity Pr,
# continuity, conduction) and the convective terms are computed element by element where they
# are needed (:mod:`.assembly`, vectorised on a pattern built once).
@fem.BilinearForm
def _laplace(T, s, w):
    return dot(grad(T), grad(s))


@fem.BilinearForm
def _buoyancy(T, v, w):  # trial temperature, test velocity: (T, v_y)
    return T * v[1]


@fem.LinearForm
def _buoyancy_offset(v, w):
    return 0.5 * v[1]


@fem.BilinearForm
def _scalar_mass(T, s, w):
    return T * s


@fem.LinearForm
def _vector_load(v, w):
    return w["f"][0] * v[0] + w["f"][1] * v[1]


@fem.LinearForm
def _scalar_load(s, w):
    return w["f"] * s


class TaylorHood:
    """The discrete problem on an n x n graded mesh (2 n^2 triangles)."""

    def __init__(self, n: int, ra: float, pr: float, horizontal_walls: str = "adiabatic",
                 grading: float = 1.0, aspect: float = 1.0, intorder: int = 4,
                 forcing=None):
        self.n, self.ra, self.pr, self.aspect = n, float(ra), float(pr), aspect
        ny = max(1, int(round(n * aspect)))
        self.x = graded_points(n, grading)
        self.y = graded_points(ny, grading, aspect)
        self.mesh = fem.MeshTri.init_tensor(self.x, self.y)
        # one basis per field (velocity P2^2, pressure P1, temperature P2) and the global
        # numbering [u | p | T]; the composite basis of the one-form reference is built only
        # when asked for (:meth:`composite`), its values would be most of the model's memory
        self.intorder = intorder
        self.bu = fem.Basis(self.mesh, fem.ElementVector(fem.ElementTriP2()), intorder=intorder)
        self.bp = fem.Basis(self.mesh, fem.ElementTriP1(), intorder=intorder)
        self.bT = fem.Basis(self.mesh, fem.ElementTriP2(), intorder=intorder)
        nu, npr, nT = self.bu.N, self.bp.N, self.bT.N
        self.N = nu + npr + nT
        self.iu, self.ip = np.arange(nu), nu + np.arange(npr)
        self.iT = nu + npr + np.arange(nT)
        self._composite = None
        tol = 1e-12
        xu, yu = self.bu.doflocs

        def on_wall(x, y):
            return (x < tol) | (x > 1 - tol) | (y < tol) | (y > aspect - tol)

        xT, yT = self.bT.doflocs
        self.hot_T = self.iT[xT < tol]
        self.cold_T = self.iT[xT > 1 - tol]
        if horizontal_walls == "adiabatic":
            dir_T = (xT < tol) | (xT > 1 - tol)
        else:
            dir_T = on_wall(xT, yT)
        self.dirichlet = np.concatenate([self.iu[on_wall(xu, yu)], self.iT[dir_T],
                                         self.ip[:1]])
        self.T_dirichlet_values = np.zeros(self.N)
        self.T_dirichlet_values[self.iT[dir_T]] = 1.0 - xT[dir_T]
        self.n_unknowns = {"u": self.iu.size, "p": self.ip.size, "T": self.iT.size}
        self._T_local = np.full(self.N, -1)
        self._T_local[self.iT] = np.arange(self.iT.size)
        # optional body forces (manufactured solutions): forcing = (f_u(x, y), f_T(x, y))
        self._forcing_vector = None
        if forcing is not None:
            qx = self.bT.mapping.F(self.bT.X)  # quadrature points (2, elements, points)
            fu = np.asarray(forcing[0](qx[0], qx[1]))
            fT = np.asarray(forcing[1](qx[0], qx[1]))
            self._forcing_vector = self.join(-_vector_load.assemble(self.bu, f=fu), None,
                                             -_scalar_load.assemble(self.bT, f=fT))
        self._x2 = np.unique(self.bT.doflocs[0])
        self._y2 = np.unique(self.bT.doflocs[1])
        # Ra-independent parts, shared by the copies of :meth:`with_ra`
        bu, bT = self.bu, self.bT
        # K (viscous, pressure, continuity, conduction) is computed element by element where
        # it is needed (:mod:`.assembly`); the buoyancy coupling is kept
        self._B = self.place((_buoyancy.assemble(bT, bu), self.iu, self.iT))
        self._f_half = self.join(_buoyancy_offset.assemble(bu), None, None)
        self._grid_probes = None
        # Newton's linear solver (factors reused across iterations), shared by the copies of
        # :meth:`with_ra`; the Ra of the factors is its reuse key
        self.free_order = self._nested_dissection(np.setdiff1d(np.arange(self.N),
                                                               self.dirichlet))
        self.assembly = PatternAssembly(self, self.free_order)
        self.bp.basis = None  # the pressure's values are no longer needed either
        # every integral from here on goes through the scalar basis (:mod:`.assembly`): the
        # velocity basis's own values (a quarter of the model's memory) are released
        self.bu.basis = None
        self.linear_solver = ReusedFactorisation(rtol=1e-10, max_its=12, reuse_below=1e-2,
                                                 factorise=SymmetricOrderLU)
        # the vector P2 basis stores (u, v) per node interleaved (scikit-fem ElementVector)
        xu = self.bu.doflocs
        self._u_interleaved = bool(np.allclose(xu[:, 0::2], xu[:, 1::2]))

    def with_ra(self, ra: float) -> "TaylorHood":
        """The same mesh, bases and Ra-independent matrices at another Ra (continuation)."""
        other = copy.copy(self)
        other.ra = float(ra)
        return other

    def _nested_dissection(self, free: np.ndarray) -> np.ndarray:
        """The free DOFs in the order Newton factorises them: the P2 node grid (every DOF sits
        on one of its nodes) by :func:`cavitybench.numerics.sparse_lu.grid_nested_dissection`, cut
        along vertex lines, and within a node u, v before p before T.

        Measured on the Ra = 1e6 Jacobian (SuperLU in symmetric mode, diagonal pivots):
        30^2 2.53M nonzeros in L + U and 0.14 s against COLAMD's 5.05M and 0.45 s; 64^2
        15.8M and 1.06 s against 40.2M and 4.6 s (MUMPS's own analysis: 2.88M and 17.1M).
        """
        N = self.N
        xy, kind = np.zeros((2, N)), np.zeros(N, dtype=int)
        for idx, b, k in ((self.iu, self.bu, 0), (self.ip, self.bp, 1), (self.iT, self.bT, 2)):
            xy[:, idx], kind[idx] = b.doflocs, k
        nx2, ny2 = self._x2.size, self._y2.size
        i = np.searchsorted(0.5 * (self._x2[1:] + self._x2[:-1]), xy[0])
        j = np.searchsorted(0.5 * (self._y2[1:] + self._y2[:-1]), xy[1])
        rank = np.empty(nx2 * ny2, dtype=int)
        rank[grid_nested_dissection(nx2, ny2, width=1, stride=2)] = np.arange(nx2 * ny2)
        key = rank[i * ny2 + j] * 3 + kind
        return free[np.argsort(key[free], kind="stable")]

    def join(self, u, p, T) -> np.ndarray:
        """A global vector from its field parts (None: zero)."""
        z = np.zeros(self.N)
        for idx, part in ((self.iu, u), (self.ip, p), (self.iT, T)):
            if part is not None:
                z[idx] = part
        return z

    def place(self, *blocks) -> sp.csr_matrix:
        """The global N x N matrix (CSR) of field blocks (matrix, row DOFs, column DOFs)."""
        blocks = [(A.tocoo(), r, c) for A, r, c in blocks]
        rows = np.concatenate([r[A.row] for A, r, _ in blocks])
        cols = np.concatenate([c[A.col] for A, _, c in blocks])
        vals = np.concatenate([A.data for A, _, _ in blocks])
        return sp.csr_matrix((vals, (rows, cols)), shape=(self.N, self.N))

    def conduction_state(self) -> np.ndarray:
        return self.join(None, None, 1.0 - self.bT.doflocs[0])

    def composite(self):
        """(basis, index): scikit-fem's composite basis of the one element P2^2 x P1 x P2 and
        the composite index of each global DOF (the reference assembly; built on first use)."""
        if self._composite is None:
            el = fem.ElementVector(fem.ElementTriP2()) * fem.ElementTriP1() * fem.ElementTriP2()
            basis = fem.Basis(self.mesh, el, intorder=self.intorder)
            index = np.concatenate(basis.split_indices())
            self._composite = (basis, index)
        return self._composite

    def _fields(self, z):
        basis, index = self.composite()
        zc = np.zeros(self.N)
        zc[index] = z
        U, P, TT = basis.interpolate(zc)
        return dict(U=U, P=P, TT=TT, pr=self.pr, b=self.ra * self.pr)

    def mass_matrix(self):
        """The P2 velocity and temperature mass (zero on the pressure), global CSR: the M of
        the transient form M dz/dt + R(z) = 0."""
        Ms = _scalar_mass.assemble(self.bT)
        rows, cols, vals = self.assembly.vector_mass(Ms)
        return self.place((sp.coo_matrix((vals, (rows, cols)), shape=(self.bu.N,) * 2),
                           self.iu, self.iu), (Ms, self.iT, self.iT))

    def residual(self, z):
        """R(z) = K z - b (B z - f_1/2) + convection(z) (+ forcing), b = Ra Pr."""
        b = self.ra * self.pr
        R = self.K_times(z) - b * (self._B @ z - self._f_half) + self.assembly.residual(z)
        if self._forcing_vector is not None:
            R = R + self._forcing_vector
        return R

    def jacobian(self, z):
        """J(z) = K - b B + the linearised convection (global CSR, Dirichlet rows and columns
        included; Newton uses :meth:`jacobian_free`)."""
        return (self.assembly.element_matrix(z) - (self.ra * self.pr) * self._B).tocsr()

    def K_times(self, z) -> np.ndarray:
        """K z (the linear part: viscous, pressure, continuity and conduction terms)."""
        return self.assembly.K_times(z)

    def jacobian_free(self, z, shift: float = 0.0, mass=None):
        """The free block of J(z) (+ ``shift`` times the mass, as pattern data ``mass``) in
        :attr:`free_order`, CSC."""
        a = self.assembly
        return a.free_block(a.jacobian_data(z, self.ra * self.pr, shift, mass))

    def jacobian_monolithic(self, z):
        """The Jacobian assembled in one form on the composite basis (the reference)."""
        basis, index = self.composite()
        return _jacobian.assemble(basis, **self._fields(z)).tocsr()[index][:, index]

    def residual_monolithic(self, z):
        basis, index = self.composite()
        R = _residual.assemble(basis, **self._fields(z))[index]
        if self._forcing_vector is not None:
            R = R + self._forcing_vector
        return R

    def newton_update(self, z, R):
        """Solve J dz = R with dz = 0 on the Dirichlet DOFs.

        The LU factorisation dominates a Newton step: SuperLU on the free block in
        nested-dissection order (:meth:`_nested_dissection`), reused as the preconditioner of
        GMRES near convergence at the same Ra (:class:`cavitybench.numerics.newton.
        ReusedFactorisation`; measured at 32^2: across a continuation step GMRES failed after
        12 iterations at both stage starts of the continuation to 1e6).
        """
        order = self.free_order
        dz = np.zeros_like(z)
        dz[order] = self.linear_solver.solve(self.jacobian_free(z), R[order], self.ra,
                                             float(np.linalg.norm(z)))
        return dz

    def reduced_residual(self, z):
        R = self.residual(z)
        R[self.dirichlet] = 0.0
        return R

    # ------------------------------------------------------------------ outputs
    def nusselt(self, z, R=None):
        """(Nu_hot_mean, Nu_cold_mean): sums of the unreduced energy residual on the walls."""
        R = self.residual(z) if R is None else R
        return (float(R[self.hot_T].sum()) / self.aspect,
                -float(R[self.cold_T].sum()) / self.aspect)

    def local_nusselt(self, z, R=None):
        """Local Nu on the hot and cold walls: the consistent (residual) wall flux projected
        onto the continuous P1 trace of the wall (:func:`cavitybench.api.fields.
        consistent_wall_nusselt`). Returns (y, Nu_hot(y)), (y, Nu_cold(y)) at the wall
        vertices. The wall means stay the residual's sums (:meth:`nusselt`)."""
        R = self.residual(z) if R is None else R
        out = []
        for dofs, sign in ((self.hot_T, 1.0), (self.cold_T, -1.0)):
            y = self.bT.doflocs[1][self._T_local[dofs]]
            out.append(consistent_wall_nusselt(y, sign * R[dofs]))
        return out[0], out[1]

    def sample_grid(self):
        """The P2 node coordinates: a tensor grid (vertices and edge midpoints)."""
        return self._x2, self._y2

    def fields_on_grid(self, z):
        """u, v, T, p, psi, qx on the P2 node grid (arrays [i, j]).

        On the triangulated tensor mesh the P2 nodes (vertices, edge midpoints and the
        midpoints of the diagonals, which are the rectangle centres) are exactly the tensor
        grid x2 x y2: P2 fields are read off their DOFs; only p (P1) and dT/dx are evaluated
        by point location.
        """
        x2, y2 = self._x2, self._y2
        X, Y = np.meshgrid(x2, y2, indexing="ij")
        pts = np.vstack([X.ravel(), Y.ravel()])
        shape = X.shape
        zu, zp, zT = z[self.iu], z[self.ip], z[self.iT]
        if self._grid_probes is None:  # one point location, cached per mesh
            cells, loc = self.locate(pts)
            self._grid_probes = (self._grid_order(self.bT), cells, loc[:, :, np.newaxis])
        order, cells, loc = self._grid_probes
        T = zT[order]
        u = zu[0::2][order] if self._u_interleaved else zu[:zu.size // 2][order]
        v = zu[1::2][order] if self._u_interleaved else zu[zu.size // 2:][order]
        p = self._evaluate(self.bp, zp, cells, loc).reshape(shape)
        psi = self.streamfunction(z)[order]
        # T_x from the P2 field: differentiate the P2 interpolant exactly at the points
        Tx = self._evaluate(self.bT, zT, cells, loc, derivative=0).reshape(shape)
        return {"u": u, "v": v, "T": T, "p": p, "psi": psi, "qx": u * T - Tx}

    def locate(self, pts):
        """Triangle containing each point and its reference coordinates (2, n).

        The mesh is a tensor mesh, each rectangle split into two triangles, so the rectangle
        of a point is found by bisection on the 1D coordinates and the triangle by the sign of
        its reference coordinates: no search tree (measured on the 4225 node-grid points of 32^2:
        1.3 ms, against 0.58 s for scikit-fem's general element finder and inverse mapping).
        A point on an edge goes to one of its triangles.
        """
        mapping = self.bT.mapping
        invA, b = mapping.invA, mapping.b
        nx, ny = self.x.size - 1, self.y.size - 1
        centre = self.mesh.p[:, self.mesh.t].mean(axis=1)
        rect = (np.searchsorted(self.x, centre[0]) - 1) * ny + np.searchsorted(self.y,
                                                                              centre[1]) - 1
        by_rect = np.argsort(rect, kind="stable").reshape(nx * ny, 2)  # two per rectangle
        i = np.clip(np.searchsorted(self.x, pts[0]) - 1, 0, nx - 1)
        j = np.clip(np.searchsorted(self.y, pts[1]) - 1, 0, ny - 1)
        pair = by_rect[i * ny + j]  # the two candidate triangles of each point

        def reference(c):
            loc = np.einsum("abn,bn->an", invA[:, :, c], pts - b[:, c])
            return loc, np.minimum(loc.min(axis=0), 1.0 - loc.sum(axis=0)) >= -1e-10

        loc0, in0 = reference(pair[:, 0])
        loc1, in1 = reference(pair[:, 1])
        if not np.all(in0 | in1):
            raise ValueError("point outside the mesh")
        # on the shared diagonal both contain the point: the first one is taken
        return np.where(in0, pair[:, 0], pair[:, 1]), np.where(in0, loc0, loc1)

    def _grid_order(self, b):
        """(nx2, ny2) array of the DOF index of basis ``b`` at each grid node."""
        xd, yd = b.doflocs
        i = np.searchsorted(self._x2, xd)
        j = np.searchsorted(self._y2, yd)
        order = np.full((self._x2.size, self._y2.size), -1)
        order[i, j] = np.arange(xd.size)
        if np.any(order < 0) or not (np.allclose(self._x2[i], xd) and
                                     np.allclose(self._y2[j], yd)):
            raise RuntimeError("P2 nodes are not a tensor grid")
        return order

    @staticmethod
    def _evaluate(b, zb, cells, loc, derivative=None):
        """A scalar field of basis ``b`` (DOFs ``zb``) at located points: the value, or its
        derivative along axis ``derivative``, from the element containing each point."""
        out = np.zeros(cells.size)
        for k in range(b.Nbfun):
            phi = b.elem.gbasis(b.mapping, loc, k, tind=cells)[0]
            g = np.asarray(phi)[:, 0] if derivative is None else phi.grad[derivative][:, 0]
            out += zb[b.element_dofs[k, cells]] * g
        return out

    def streamfunction(self, z):
        """psi (P2, zero on the walls) from -lap psi = omega = dv/dx - du/dy."""
        bT = self.bT
        K = _laplace.assemble(bT)
        f = self.assembly.vorticity_load(z)
        D = bT.get_dofs().all()
        return fem.solve(*fem.condense(K, f, D=D))

    def integral_qx(self, z):
        """int int (u T - dT/dx) dx dy with the element quadrature."""
        return self.assembly.integral(z, lambda U, dU, T, dT: U[0] * T - dT[0])
