"""Streamfunction-temperature Chebyshev collocation of the steady cavity, and its Newton system.

Unknowns. With u = d psi / dy, v = -d psi / dx (vorticity omega = -lap psi) and T = (1 - x) +
theta, the steady Boussinesq equations of :mod:`cavitybench.api.scene` become

    R_psi = Pr lap^2 psi - psi_y (lap psi)_x + psi_x (lap psi)_y - Ra Pr T_x = 0,
    R_T   = lap T - psi_y T_x + psi_x T_y = 0,

collocated at the interior Gauss-Lobatto nodes of [0, 1] x [0, A] (nx + 1 by ny + 1 nodes).
psi is represented by its interior values in the clamped basis psi = (1 - xi^2)(1 - eta^2) q
(:func:`.chebyshev.clamped_matrices`): psi = d psi / dn = 0 hold exactly on every wall. theta
vanishes on the isothermal walls x = 0, 1 (and on y = 0, A for perfectly conducting walls,
where the base 1 - x is the wall temperature); for adiabatic walls its values on y = 0, A are
eliminated through d theta / dy = 0 there, so theta's unknowns are also its interior values.
The base 1 - x satisfies every boundary condition itself, so theta's are homogeneous.

Centro-symmetry. The point reflection (x, y) -> (1 - x, A - y) maps a solution onto a
solution with psi even and theta (like T - 1/2) odd. The nodes are symmetric, so the mirror of
interior node k (flattened, C order) is node M - 1 - k: the symmetric solutions are spanned by
the first ceil(M/2) values of psi and the first floor(M/2) of theta (the centre, when there is
one, has theta = 0), and R_psi is then even, R_T odd. Newton on the reduced system (residual
rows at the representative nodes, Jacobian columns folded with their mirrors) has half the
unknowns: an eighth of the dense LU's work, a quarter of its memory.

Jacobian. The residual is quadratic, and its derivative is assembled exactly from the same
Kronecker-product operators (dense where lap^2 couples x and y, sparse elsewhere).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import chebyshev as cheb


@dataclass(frozen=True)
class Symmetry:
    """The centro-symmetric subspace of M interior values per field (or the whole space)."""

    M: int
    reduced: bool = True

    @property
    def n_even(self) -> int:
        return (self.M + 1) // 2 if self.reduced else self.M

    @property
    def n_odd(self) -> int:
        return self.M // 2 if self.reduced else self.M

    def expand(self, half: np.ndarray, parity: int) -> np.ndarray:
        """Full values from the representatives (parity +1: even, -1: odd)."""
        if not self.reduced:
            return half
        full = np.zeros(self.M)
        n = half.size
        full[:n] = half
        mirror = self.M // 2  # values with a distinct mirror
        full[self.M - mirror:][::-1] += parity * half[:mirror]
        return full

    def restrict(self, full: np.ndarray, parity: int) -> np.ndarray:
        """Representatives of a vector (residual rows at the representative nodes)."""
        return full[: (self.n_even if parity > 0 else self.n_odd)]

    def fold(self, A, parity: int):
        """Columns of ``A`` (M of them) folded onto the representatives: the operator applied
        to :meth:`expand` of its argument."""
        if not self.reduced:
            return A
        n = self.n_even if parity > 0 else self.n_odd
        mirror = self.M // 2
        cols = np.arange(n)
        if sp.issparse(A):  # A P, P the (M, n) folding matrix
            k = np.arange(mirror)
            P = sp.csr_matrix((np.concatenate([np.ones(n), np.full(mirror, float(parity))]),
                               (np.concatenate([cols, self.M - 1 - k]),
                                np.concatenate([cols, k]))), shape=(self.M, n))
            return (A.tocsr() @ P).tocsr()
        out = A[:, :n].copy()
        mirrored = A[:, self.M - mirror:][:, ::-1]  # a view: column M - 1 - k for k < mirror
        if parity > 0:
            out[:, :mirror] += mirrored
        else:
            out[:, :mirror] -= mirrored
        return out


def _rows(kron_parts, nrows: int) -> np.ndarray:
    """The first ``nrows`` rows of sum_k c_k kron(A_k, B_k), block row by block row (no
    temporary as large as the result). ``kron_parts``: (c, A, B) with A (mx, mx), B (my, my)."""
    my = kron_parts[0][2].shape[0]
    mx = kron_parts[0][1].shape[1]
    ri = -(-nrows // my)
    out = np.zeros((ri * my, mx * my))
    for c, A, B in kron_parts:
        for i in range(ri):
            block = out[i * my:(i + 1) * my].reshape(my, mx, my)
            block += c * A[i][None, :, None] * B[:, None, :]
    return out[:nrows]


def _add_scaled(block: np.ndarray, S, scale: np.ndarray, factor: float = 1.0) -> None:
    """block += factor diag(scale) S for a sparse S (COO triplets, no duplicates), in place."""
    block[S.row, S.col] += factor * scale[S.row] * S.data


class StreamfunctionTemperature:
    """The collocated steady problem on (nx + 1) x (ny + 1) Gauss-Lobatto nodes.

    Parameters
    ----------
    nx, ny : int
        Polynomial degrees in x and y (nodes per side minus one).
    pr, aspect : float
    walls : {"adiabatic", "conducting"}
    reduced : bool
        Newton on the centro-symmetric subspace (the default) or on the full system.

    The Rayleigh number is an argument of :meth:`residual` and :meth:`jacobian`, not of the
    model: a continuation in Ra reuses the operators.
    """

    def __init__(self, nx: int, ny: int, pr: float, aspect: float, walls: str,
                 reduced: bool = True):
        self.nx, self.ny, self.pr, self.aspect, self.walls = nx, ny, pr, aspect, walls
        self.mx, self.my = nx - 1, ny - 1
        self.M = self.mx * self.my
        self.sym = Symmetry(self.M, reduced)
        self.x = (cheb.nodes(nx) + 1.0) / 2.0
        self.y = aspect * (cheb.nodes(ny) + 1.0) / 2.0
        sx, sy = 2.0, 2.0 / aspect  # d/dx = 2 d/dxi, d/dy = (2/A) d/deta
        # psi: clamped matrices, all rows (for the fields) and interior rows (for the system)
        cx, cy = cheb.clamped_matrices(nx, 4), cheb.clamped_matrices(ny, 4)
        self.psi_x_all = [c * sx**k for k, c in enumerate(cx)]  # (nx+1, mx)
        self.psi_y_all = [c * sy**k for k, c in enumerate(cy)]
        self.Px = [c[1:-1] for c in self.psi_x_all]  # (mx, mx); Px[0] = I
        self.Py = [c[1:-1] for c in self.psi_y_all]
        # theta: zero on x = 0, 1; in y zero (conducting) or eliminated by d/dy = 0 (adiabatic)
        dx, dy = cheb.derivative_matrices(nx, 2), cheb.derivative_matrices(ny, 2)
        self.ext_x = np.vstack([np.zeros((1, self.mx)), np.eye(self.mx), np.zeros((1, self.mx))])
        self.ext_y = self._extension_y(dy[0])
        self.T_x_all = [self.ext_x] + [d @ self.ext_x * sx**(k + 1) for k, d in enumerate(dx)]
        self.T_y_all = [self.ext_y] + [d @ self.ext_y * sy**(k + 1) for k, d in enumerate(dy)]
        self.Qx = [m[1:-1] for m in self.T_x_all]
        self.Qy = [m[1:-1] for m in self.T_y_all]
        self._ops_by_class: dict = {}

    def _extension_y(self, D1: np.ndarray) -> np.ndarray:
        """(ny+1, my): theta at every y node from its interior values."""
        my = self.my
        E = np.vstack([np.zeros((1, my)), np.eye(my), np.zeros((1, my))])
        if self.walls == "conducting":
            return E
        # rows 0 and ny of D1 theta = 0, solved for theta_0, theta_ny
        ends = [0, self.ny]
        A = D1[np.ix_(ends, ends)]
        B = D1[np.ix_(ends, range(1, self.ny))]
        E[ends] = -np.linalg.solve(A, B)
        return E

    # ------------------------------------------------------------------ unknowns
    @property
    def n_unknowns(self) -> int:
        return self.sym.n_even + self.sym.n_odd

    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Psi and theta on the interior grid, (mx, my) each, from the unknowns."""
        ne = self.sym.n_even
        psi = self.sym.expand(z[:ne], +1).reshape(self.mx, self.my)
        theta = self.sym.expand(z[ne:], -1).reshape(self.mx, self.my)
        return psi, theta

    def join(self, psi: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The unknowns from interior psi and theta (their symmetric parts when reduced)."""
        p, t = psi.ravel(), theta.ravel()
        if self.sym.reduced:
            p = 0.5 * (p + p[::-1])
            t = 0.5 * (t - t[::-1])
        return np.concatenate([self.sym.restrict(p, +1), self.sym.restrict(t, -1)])

    def conduction_state(self) -> np.ndarray:
        return np.zeros(self.n_unknowns)

    # ------------------------------------------------------------------ residual
    def derivatives(self, psi, theta) -> dict:
        """Derivatives of psi and T at the interior nodes (arrays (mx, my))."""
        Px, Py, Qx, Qy = self.Px, self.Py, self.Qx, self.Qy
        d = {
            "psi_x": Px[1] @ psi,
            "psi_y": psi @ Py[1].T,
            "lap_psi_x": Px[3] @ psi + Px[1] @ psi @ Py[2].T,
            "lap_psi_y": Px[2] @ psi @ Py[1].T + psi @ Py[3].T,
            "bilap_psi": Px[4] @ psi + 2.0 * Px[2] @ psi @ Py[2].T + psi @ Py[4].T,
            "T_x": -1.0 + Qx[1] @ theta,
            "T_y": theta @ Qy[1].T,
            "lap_T": Qx[2] @ theta + theta @ Qy[2].T,
        }
        return d

    def residual(self, z: np.ndarray, ra: float) -> np.ndarray:
        """The collocation residual at the representative interior nodes."""
        d = self.derivatives(*self.split(z))
        r_psi = (self.pr * d["bilap_psi"] - d["psi_y"] * d["lap_psi_x"]
                 + d["psi_x"] * d["lap_psi_y"] - ra * self.pr * d["T_x"])
        r_T = d["lap_T"] - d["psi_y"] * d["T_x"] + d["psi_x"] * d["T_y"]
        return np.concatenate([self.sym.restrict(r_psi.ravel(), +1),
                               self.sym.restrict(r_T.ravel(), -1)])

    # ------------------------------------------------------------------ Jacobian
    def _rows_of(self, parity: int) -> int:
        """Representative rows (and unknowns) of a field of this parity."""
        return self.sym.n_even if parity > 0 else self.sym.n_odd

    def _operators(self, parity: int = +1) -> dict:
        """The linear operators of the Jacobian for perturbations with psi of ``parity`` (T of
        the opposite one): rows at the representative nodes, columns folded (built once per
        model and class; the dense ones are the bi-Laplacian and the gradients of the
        Laplacian). ``parity`` +1 is the class of the steady solution itself."""
        if parity in self._ops_by_class:
            return self._ops_by_class[parity]
        Px, Py, Qx, Qy = self.Px, self.Py, self.Qx, self.Qy
        Ix, Iy = np.eye(self.mx), np.eye(self.my)
        sym, pp, pt = self.sym, parity, -parity
        npsi, nT = self._rows_of(pp), self._rows_of(pt)
        rows = max(npsi, nT)

        def sparse_rows(A, B, n=rows):
            return sp.kron(sp.csr_matrix(A), sp.csr_matrix(B), format="csr")[:n]

        ops = {}
        ops["bilap"] = sym.fold(_rows([(1.0, Px[4], Iy), (2.0, Px[2], Py[2]),
                                       (1.0, Ix, Py[4])], npsi), pp)
        ops["lap_x"] = sym.fold(_rows([(1.0, Px[3], Iy), (1.0, Px[1], Py[2])], npsi), pp)
        ops["lap_y"] = sym.fold(_rows([(1.0, Px[2], Py[1]), (1.0, Ix, Py[3])], npsi), pp)
        dpx, dpy = sparse_rows(Px[1], Iy), sparse_rows(Ix, Py[1])
        ops["psi_x"] = sym.fold(dpx[:npsi], pp)
        ops["psi_y"] = sym.fold(dpy[:npsi], pp)
        ops["psi_x_T"] = sym.fold(dpx[:nT], pp)
        ops["psi_y_T"] = sym.fold(dpy[:nT], pp)
        dtx = sparse_rows(Qx[1], Iy)
        ops["T_x_psi"] = sym.fold(dtx[:npsi], pt)  # the buoyancy term, on psi rows
        ops["T_x"] = sym.fold(dtx[:nT], pt)
        ops["T_y"] = sym.fold(sparse_rows(Ix, Qy[1], nT), pt)
        ops["lap_T"] = sym.fold(sparse_rows(Qx[2], Iy, nT) + sparse_rows(Ix, Qy[2], nT), pt)
        # the mass of the psi rows: d/dt lap psi = R_psi (the vorticity equation, omega = -lap psi)
        ops["lap_psi"] = sym.fold(sparse_rows(Px[2], Iy, npsi) + sparse_rows(Ix, Py[2], npsi),
                                  pp)
        for name in ("psi_x", "psi_y", "psi_x_T", "psi_y_T", "T_x_psi", "T_x", "T_y", "lap_T",
                     "lap_psi"):
            coo = ops[name].tocoo()
            coo.sum_duplicates()
            ops[name] = coo
        self._ops_by_class[parity] = ops
        return ops

    def jacobian(self, z: np.ndarray, ra: float, parity: int = +1) -> np.ndarray:
        """The exact Jacobian of :meth:`residual` at the (symmetric) state ``z``, dense,
        assembled in place (one temporary of the psi-psi block's size). ``parity`` -1: the
        Jacobian on the other symmetry class (psi odd, T even), which the linearisation about a
        centro-symmetric state decouples from the first (:mod:`.stability`)."""
        ops = self._operators(parity)
        d = {k: v.ravel() for k, v in self.derivatives(*self.split(z)).items()}
        npsi, nT = self._rows_of(parity), self._rows_of(-parity)

        # Fortran order: LAPACK factorises it in place (a C-order array would be copied, and
        # at N = 128 that copy alone is 2 GB)
        J = np.zeros((npsi + nT, npsi + nT), order="F")
        Jpp, JpT, JTp, JTT = J[:npsi, :npsi], J[:npsi, npsi:], J[npsi:, :npsi], J[npsi:, npsi:]
        np.multiply(self.pr, ops["bilap"], out=Jpp)
        tmp = np.multiply(d["psi_y"][:npsi, None], ops["lap_x"])
        Jpp -= tmp
        np.multiply(d["psi_x"][:npsi, None], ops["lap_y"], out=tmp)
        Jpp += tmp
        del tmp
        _add_scaled(Jpp, ops["psi_y"], d["lap_psi_x"], -1.0)
        _add_scaled(Jpp, ops["psi_x"], d["lap_psi_y"])
        _add_scaled(JpT, ops["T_x_psi"], np.ones(npsi), -ra * self.pr)
        _add_scaled(JTp, ops["psi_x_T"], d["T_y"])
        _add_scaled(JTp, ops["psi_y_T"], d["T_x"], -1.0)
        _add_scaled(JTT, ops["lap_T"], np.ones(nT))
        _add_scaled(JTT, ops["T_x"], d["psi_y"], -1.0)
        _add_scaled(JTT, ops["T_y"], d["psi_x"])
        return J

    def mass(self, parity: int = +1):
        """The mass matrix B of the linearised dynamics B dz/dt = J z on a symmetry class
        (sparse): the clamped Laplacian on the psi rows (d/dt lap psi = R_psi), the identity
        on the T rows (dT/dt = R_T). Nonsingular: the streamfunction form has no constraint
        rows."""
        ops = self._operators(parity)
        nT = self._rows_of(-parity)
        return sp.block_diag([ops["lap_psi"].tocsr(), sp.identity(nT, format="csr")],
                             format="csr")

    # ------------------------------------------------------------------ fields
    def nodal_fields(self, z: np.ndarray) -> dict:
        """psi, u, v, T, dT/dx and qx = u T - dT/dx on all (nx+1) x (ny+1) nodes."""
        psi, theta = self.split(z)
        X, Y = self.psi_x_all, self.psi_y_all
        base = (1.0 - self.x)[:, None] * np.ones(self.ny + 1)[None, :]
        T = base + self.T_x_all[0] @ theta @ self.T_y_all[0].T
        T_x = -1.0 + self.T_x_all[1] @ theta @ self.T_y_all[0].T
        u = X[0] @ psi @ Y[1].T
        v = -(X[1] @ psi @ Y[0].T)
        return {"u": u, "v": v, "T": T, "psi": X[0] @ psi @ Y[0].T, "T_x": T_x,
                "qx": u * T - T_x}

    def interpolate_from(self, other: "StreamfunctionTemperature", z: np.ndarray) -> np.ndarray:
        """Unknowns of this model from a solution of another (any degrees), exactly the other's
        polynomials evaluated here (grid sequencing): psi through its clamped factor q =
        psi / ((1 - xi^2)(1 - eta^2)), theta through its values at every node."""
        psi, theta = other.split(z)
        xi_o, eta_o = cheb.nodes(other.nx)[1:-1], cheb.nodes(other.ny)[1:-1]
        q = np.zeros((other.nx + 1, other.ny + 1))
        q[1:-1, 1:-1] = psi / np.outer(1 - xi_o**2, 1 - eta_o**2)
        xi, eta = cheb.nodes(self.nx)[1:-1], cheb.nodes(self.ny)[1:-1]
        Px = cheb.interpolation_matrix(other.nx, xi)
        Py = cheb.interpolation_matrix(other.ny, eta)
        psi_new = np.outer(1 - xi**2, 1 - eta**2) * (Px @ q @ Py.T)
        theta_full = other.T_x_all[0] @ theta @ other.T_y_all[0].T
        return self.join(psi_new, Px @ theta_full @ Py.T)
