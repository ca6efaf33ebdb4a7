"""Second-order finite differences for the vorticity-streamfunction equations.

Unknowns on the nodes x_i = i hx, y_j = j hy of a uniform grid that includes the walls
(``nx`` nodes in x, ``ny`` in y), stacked as X = [psi, omega, T], each flattened with index
k = i ny + j. With u = d psi/dy, v = -d psi/dx, omega = dv/dx - du/dy, the scene's equations
(Boussinesq, buoyancy +Ra Pr (T - 1/2) e_y, whose curl is Ra Pr dT/dx) read::

    lap psi + omega = 0
    d omega/dt = Pr lap omega - (u d/dx + v d/dy) omega + Ra Pr dT/dx
    dT/dt      = lap T       - (u d/dx + v d/dy) T

discretised with central differences (5-point Laplacian). Boundary conditions:

- psi = 0 on every wall;
- wall vorticity from psi_n = 0: Thom's formula omega_w = -2 psi_1 / h^2 (default; globally
  second order, Huang & Wetton 1996) or Jensen's omega_w = -(8 psi_1 - psi_2) / (2 h^2);
  corner vorticity is not used by the 5-point stencil and is set to 0;
- T = 1 at x = 0 and T = 0 at x = 1; top and bottom either adiabatic (the energy equation on the
  wall node with the mirror condition T_{-1} = T_{1}) or conducting (T = 1 - x).

Everything linear is one constant sparse matrix; the advection terms (Jacobians J(psi, .)) are
the only nonlinearity, so the Newton Jacobian is that matrix plus four row-scaled difference
operators.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


def _stencil(size: int, rows: np.ndarray, terms) -> sp.csr_matrix:
    """CSR matrix with, for each (column offset, value) of ``terms``, the entry
    (k, k + offset) = value in every row k of ``rows``; canonical (sorted, no duplicates)."""
    r = np.concatenate([rows] * len(terms))
    c = np.concatenate([rows + off for off, _ in terms])
    v = np.concatenate([np.full(rows.size, val) for _, val in terms])
    out = sp.csr_matrix((v, (r, c)), shape=(size, size))
    out.sum_duplicates()
    return out


def _entry_rows(M: sp.csr_matrix) -> np.ndarray:
    """The row of each stored entry of a CSR matrix."""
    return np.repeat(np.arange(M.shape[0]), np.diff(M.indptr))


def _rows(M: sp.csr_matrix, mask: np.ndarray) -> sp.csr_matrix:
    """diag(mask) M for a boolean mask: M's rows where ``mask``, the others empty; exact zeros
    dropped, as the product would."""
    keep = np.repeat(mask, np.diff(M.indptr)) & (M.data != 0)
    rows = _entry_rows(M)[keep]
    indptr = np.concatenate(([0], np.cumsum(np.bincount(rows, minlength=M.shape[0]))))
    return sp.csr_matrix((M.data[keep], M.indices[keep], indptr), shape=M.shape)


def _eye(mask: np.ndarray) -> sp.csr_matrix:
    """The identity's rows where ``mask``."""
    k = np.flatnonzero(mask)
    return sp.csr_matrix((np.ones(k.size), (k, k)), shape=(mask.size, mask.size))


def _assemble(pieces, n: int) -> sp.csr_matrix:
    """The 3n x 3n matrix of n x n pieces placed at (block row, block column); canonical CSR.
    Pieces never overlap, so no entry is a sum."""
    rows, cols, vals = [], [], []
    for bi, bj, M in pieces:
        M = M.tocoo()
        rows.append(M.row + bi * n)
        cols.append(M.col + bj * n)
        vals.append(M.data)
    out = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                        shape=(3 * n, 3 * n))
    out.sum_duplicates()
    return out


@dataclass
class Grid:
    """Uniform node grid of the cavity [0, 1] x [0, aspect], walls included."""

    nx: int
    ny: int
    aspect: float = 1.0

    @classmethod
    def square_spacing(cls, n: int, aspect: float = 1.0) -> "Grid":
        """``n`` nodes across the width; in y the same spacing (to the nearest node)."""
        return cls(n, max(3, int(round((n - 1) * aspect)) + 1), aspect)

    @property
    def hx(self) -> float:
        return 1.0 / (self.nx - 1)

    @property
    def hy(self) -> float:
        return self.aspect / (self.ny - 1)

    @property
    def x(self) -> np.ndarray:
        return np.linspace(0.0, 1.0, self.nx)

    @property
    def y(self) -> np.ndarray:
        return np.linspace(0.0, self.aspect, self.ny)

    @property
    def size(self) -> int:
        return self.nx * self.ny

    def masks(self):
        """Boolean node masks (flattened): interior, hot, cold, bottom, top (corners on x walls)."""
        i, j = np.meshgrid(np.arange(self.nx), np.arange(self.ny), indexing="ij")
        i, j = i.ravel(), j.ravel()
        hot, cold = i == 0, i == self.nx - 1
        side = ~(hot | cold)
        bottom, top = side & (j == 0), side & (j == self.ny - 1)
        interior = side & ~(bottom | top)
        return interior, hot, cold, bottom, top


class VorticityStreamfunctionFD:
    """The discrete operators and the residual F(X) = 0 of the steady equations.

    Parameters
    ----------
    grid : Grid
    ra, pr : float
    horizontal_walls : {"adiabatic", "conducting"}
    wall_vorticity : {"thom", "jensen"}
    """

    def __init__(self, grid: Grid, ra: float, pr: float, horizontal_walls: str = "adiabatic",
                 wall_vorticity: str = "thom"):
        self.grid = g = grid
        self.ra, self.pr = float(ra), float(pr)
        self.horizontal_walls = horizontal_walls
        self.wall_vorticity = wall_vorticity
        n = g.size
        self.n = n
        # Central differences on the nodes k = i ny + j; rows of wall nodes (in the direction
        # differenced) are zero and set elsewhere. The diagonal of the Laplacian is
        # -2/hx^2 + -2/hy^2 on interior nodes, -2/h^2 of the one direction on edge nodes.
        i, j = np.divmod(np.arange(n), g.ny)
        in_x = np.flatnonzero((i > 0) & (i < g.nx - 1))
        in_y = np.flatnonzero((j > 0) & (j < g.ny - 1))
        ax, ay = 0.5 / g.hx, 0.5 / g.hy
        self.Dx = _stencil(n, in_x, [(-g.ny, -ax), (g.ny, ax)])
        self.Dy = _stencil(n, in_y, [(-1, -ay), (1, ay)])
        cx, cy = 1.0 / g.hx**2, 1.0 / g.hy**2
        self.Lap = (_stencil(n, in_x, [(-g.ny, cx), (0, -2.0 / g.hx**2), (g.ny, cx)])
                    + _stencil(n, in_y, [(-1, cy), (0, -2.0 / g.hy**2), (1, cy)]))
        interior, hot, cold, bottom, top = g.masks()
        self.interior = interior
        self.hot, self.cold, self.bottom, self.top = hot, cold, bottom, top
        self._build_linear()
        self._jacobian = None

    # ------------------------------------------------------------------ building blocks
    def _wall_vorticity_matrix(self) -> sp.csr_matrix:
        """W with omega_wall = W psi on the four walls (corners excluded)."""
        g = self.grid
        rows, cols, vals = [], [], []
        idx = np.arange(g.size).reshape(g.nx, g.ny)

        def add(wall_nodes, first, second, h):
            if self.wall_vorticity == "thom":
                coef = [(first, -2.0 / h**2)]
            else:  # jensen
                coef = [(first, -8.0 / (2 * h**2)), (second, 1.0 / (2 * h**2))]
            for nb, c in coef:
                rows.append(wall_nodes)
                cols.append(nb)
                vals.append(np.full(wall_nodes.size, c))

        js = np.arange(1, g.ny - 1)
        is_ = np.arange(1, g.nx - 1)
        add(idx[0, js], idx[1, js], idx[2, js], g.hx)  # hot wall x = 0
        add(idx[-1, js], idx[-2, js], idx[-3, js], g.hx)  # cold wall x = 1
        add(idx[is_, 0], idx[is_, 1], idx[is_, 2], g.hy)  # bottom
        add(idx[is_, -1], idx[is_, -2], idx[is_, -3], g.hy)  # top
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(g.size, g.size))

    def _build_linear(self):
        g, n = self.grid, self.n
        interior, bnd = self.interior, ~self.interior
        Lap_i = _rows(self.Lap, interior)
        W = self._wall_vorticity_matrix()
        j = np.tile(np.arange(g.ny), g.nx)
        corners = (self.hot | self.cold) & ((j == 0) | (j == g.ny - 1))
        wall = bnd & ~corners
        x = np.repeat(g.x, g.ny)
        if self.horizontal_walls == "adiabatic":
            dirichlet = self.hot | self.cold
            wall_T = _rows(self._mirrored_laplacian(), self.bottom | self.top)
            t_wall = np.where(self.hot, 1.0, 0.0)
        else:
            dirichlet = bnd
            wall_T = None
            t_wall = np.where(dirichlet, 1.0 - x, 0.0)
        # (block row, block column, piece); pieces of one block hold disjoint rows.
        pieces = [
            # psi rows: interior lap psi + omega; boundary psi = 0.
            (0, 0, Lap_i), (0, 0, _eye(bnd)), (0, 1, _eye(interior)),
            # omega rows: interior Pr lap omega + Ra Pr dT/dx; wall nodes omega - W psi; the
            # four corners (unused by the 5-point stencil) omega = 0.
            (1, 0, -_rows(W, wall)), (1, 1, self.pr * Lap_i), (1, 1, _eye(wall)),
            (1, 1, _eye(corners)), (1, 2, self.ra * self.pr * _rows(self.Dx, interior)),
            # T rows: interior lap T; Dirichlet rows T; adiabatic wall rows the mirrored
            # Laplacian.
            (2, 2, Lap_i), (2, 2, _eye(dirichlet)),
        ] + ([(2, 2, wall_T)] if wall_T is not None else [])
        self.dirichlet_T = dirichlet
        self.A = _assemble(pieces, n)
        # F(X) = A X - b + N(X)
        self.b = np.concatenate([np.zeros(n), np.zeros(n), np.where(dirichlet, t_wall, 0.0)])
        self.t_wall = t_wall
        self.W = W

    def _mirrored_laplacian(self) -> sp.csr_matrix:
        """5-point Laplacian on the top and bottom wall nodes with T_{-1} = T_{1} (dT/dy = 0)."""
        g = self.grid
        idx = np.arange(g.size).reshape(g.nx, g.ny)
        rows, cols, vals = [], [], []
        for j, jn in ((0, 1), (g.ny - 1, g.ny - 2)):
            i = np.arange(1, g.nx - 1)
            k = idx[i, j]
            for c, v in ((k, -2 / g.hx**2 - 2 / g.hy**2), (idx[i - 1, j], 1 / g.hx**2),
                         (idx[i + 1, j], 1 / g.hx**2), (idx[i, jn], 2 / g.hy**2)):
                rows.append(k)
                cols.append(c)
                vals.append(np.full(k.size, v))
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(g.size, g.size))

    # ------------------------------------------------------------------ state helpers
    def split(self, X):
        n = self.n
        return X[:n], X[n:2 * n], X[2 * n:]

    def conduction_state(self) -> np.ndarray:
        """psi = omega = 0, T = 1 - x: the exact solution at Ra = 0 and the seed's initial state."""
        x = np.repeat(self.grid.x, self.grid.ny)
        return np.concatenate([np.zeros(self.n), np.zeros(self.n), 1.0 - x])

    def velocity(self, psi):
        """u = d psi/dy, v = -d psi/dx (central; zero on the walls, no slip)."""
        return self.Dy @ psi, -(self.Dx @ psi)

    # ------------------------------------------------------------------ residual and Jacobian
    def advection(self, psi, f):
        """Interior rows of u df/dx + v df/dy = psi_y f_x - psi_x f_y."""
        val = (self.Dy @ psi) * (self.Dx @ f) - (self.Dx @ psi) * (self.Dy @ f)
        return np.where(self.interior, val, 0.0)

    def residual(self, X: np.ndarray) -> np.ndarray:
        """F(X); zero at the steady discrete solution."""
        psi, om, T = self.split(X)
        F = self.A @ X - self.b
        n = self.n
        F[n:2 * n] -= self.advection(psi, om)
        F[2 * n:] -= self.advection(psi, T)
        return F

    def jacobian(self, X: np.ndarray) -> sp.csc_matrix:
        """dF/dX = A - N(X) in CSC (:class:`NewtonMatrix`, unscaled and unpermuted).

        N holds the derivatives of the interior advection rows psi_y f_x - psi_x f_y
        (f = omega, T): d/d psi = Dy diag(f_x) - Dx diag(f_y) and d/d f = Dx diag(psi_y) -
        Dy diag(psi_x), each row-scaled by the interior mask.
        """
        if self._jacobian is None:
            self._jacobian = NewtonMatrix(self)
        return self._jacobian(X)

    # ------------------------------------------------------------------ outputs
    def wall_nusselt(self, T2d: np.ndarray, flux: str = "two_point"):
        """Local Nu on the hot (x = 0) and cold (x = 1) walls at the wall nodes.

        ``one_sided``: -dT/dx from the second-order one-sided difference (-3 T0 + 4 T1 - T2)/2h.
        ``two_point``: (T0 - T1)/h, also second order here because T_xx = 0 on an isothermal
        no-slip wall (the energy equation there reduces to T_xx = 0).
        """
        h = self.grid.hx
        if flux == "one_sided":
            hot = -(-3 * T2d[0] + 4 * T2d[1] - T2d[2]) / (2 * h)
            cold = -(3 * T2d[-1] - 4 * T2d[-2] + T2d[-3]) / (2 * h)
        else:
            hot = (T2d[0] - T2d[1]) / h
            cold = (T2d[-2] - T2d[-1]) / h
        return hot, cold

    def heat_flux_x(self, psi2d, T2d, flux: str = "two_point"):
        """qx = u T - dT/dx on every node (central inside, the wall formula on x walls)."""
        g = self.grid
        u = (self.Dy @ psi2d.ravel()).reshape(g.nx, g.ny)
        Tx = (self.Dx @ T2d.ravel()).reshape(g.nx, g.ny)
        q = u * T2d - Tx
        hot, cold = self.wall_nusselt(T2d, flux)
        q[0], q[-1] = hot, cold
        return q


class NewtonMatrix:
    """The Jacobian J(X) = A - N(X) of :class:`VorticityStreamfunctionFD`, its rows scaled by
    ``row_scale`` and its rows and columns permuted by ``perm``: the matrix a Newton step
    factorises (:mod:`.newton`), in CSC, assembled by index arithmetic on a sparsity pattern
    found once per operator.

    N is linear in the state: its entries are the stored coefficients of Dx and Dy times
    state-dependent row factors (:meth:`VorticityStreamfunctionFD.jacobian`). The union of the
    patterns of A and of N's four blocks is fixed, and so is the place of each of its entries
    in the permuted CSC arrays. A call computes the values on it entry by entry as the sparse
    expression ``(diags(s) @ (A - N)).tocsc()`` permuted would (the same products and
    differences, missing entries taken as zero, exact zeros dropped), so the matrix, and every
    factorisation and solution, is the same to the last bit (``tests/test_solver_fd.py``
    compares the two) at a small part of the cost (no sparse products, stacking or
    conversions per step).

    Parameters
    ----------
    op : VorticityStreamfunctionFD
    row_scale : array of 3 n, optional
        Factor of each row (none: 1).
    perm : integer array of 3 n, optional
        Row i (and column i) of the result is row (column) ``perm[i]`` of the scaled J.
    """

    def __init__(self, op: VorticityStreamfunctionFD, row_scale: np.ndarray | None = None,
                 perm: np.ndarray | None = None):
        n, size = op.n, 3 * op.n
        self.op, self.shape = op, (size, size)
        A, Dx, Dy = op.A, op.Dx, op.Dy
        for M in (A, Dx, Dy):  # the entry-by-entry arithmetic below assumes it
            if not M.has_canonical_format:
                raise ValueError("NewtonMatrix needs operators in canonical CSR format")
        self._m = op.interior.astype(float)
        self._rows_dx, self._rows_dy = _entry_rows(Dx), _entry_rows(Dy)

        def keys(M, rows, r0=0, c0=0):  # row-major position of each stored entry
            return (rows + r0).astype(np.int64) * size + (M.indices + c0)

        # N's blocks: (row offset, column offset) of d/d psi and d/d f for f = omega, T
        blocks = ((n, 0), (n, n), (2 * n, 0), (2 * n, 2 * n))
        parts = [keys(A, _entry_rows(A))]
        for r0, c0 in blocks:
            parts += [keys(Dx, self._rows_dx, r0, c0), keys(Dy, self._rows_dy, r0, c0)]
        union = np.sort(np.concatenate(parts))  # sorted unique (np.unique hashes: slower here)
        union = union[np.concatenate(([True], union[1:] != union[:-1]))]
        self._n_union = union.size
        self._a_on_union = np.zeros(union.size)
        self._a_on_union[np.searchsorted(union, parts[0])] = A.data
        self._pos = [(np.searchsorted(union, parts[1 + 2 * b]),
                      np.searchsorted(union, parts[2 + 2 * b])) for b in range(4)]
        rows, cols = np.divmod(union, size)
        del union, parts
        scale = None if row_scale is None else np.asarray(row_scale, float)
        if perm is not None:  # entry (i, j) goes to (perm^-1 i, perm^-1 j)
            inverse = np.argsort(perm)
            rows, cols = inverse[rows], inverse[cols]
            scale = None if scale is None else scale[perm]  # by row of the result
        self._scale = scale
        self._order = np.lexsort((rows, cols))  # CSC order: by column, then row
        self._indices = rows[self._order].astype(np.int32)
        self._col_start = np.searchsorted(cols[self._order], np.arange(size + 1))

    def __call__(self, X: np.ndarray) -> sp.csc_matrix:
        op, n = self.op, self.op.n
        Dx, Dy, m = op.Dx, op.Dy, self._m
        psi = X[:n]
        px, py = Dx @ psi, Dy @ psi
        N = np.zeros(self._n_union)
        for b, f in enumerate((X[n:2 * n], X[2 * n:])):
            fx, fy = Dx @ f, Dy @ f
            (x_psi, y_psi), (x_f, y_f) = self._pos[2 * b], self._pos[2 * b + 1]
            # d/d psi = Dy diag(m f_x) - Dx diag(m f_y); d/d f = Dx diag(m psi_y) - Dy diag(m psi_x)
            N[y_psi] = Dy.data * (m * fx)[self._rows_dy]
            N[x_psi] -= Dx.data * (m * fy)[self._rows_dx]
            N[x_f] = Dx.data * (m * py)[self._rows_dx]
            N[y_f] -= Dy.data * (m * px)[self._rows_dy]
        J = np.subtract(self._a_on_union, N, out=N)[self._order]
        if self._scale is not None:
            J *= self._scale[self._indices]
        keep = J != 0
        kept = np.concatenate(([0], np.cumsum(keep)))
        return sp.csc_matrix((J[keep], self._indices[keep], kept[self._col_start]),
                             shape=self.shape)
