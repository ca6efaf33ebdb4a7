"""Vectorised assembly of the FEM Newton system on a pattern built once per mesh.

The convective terms are quadratic in the state, so their element matrices are fixed
contractions of precomputed basis values (P2 values and gradients at the quadrature points,
weights with the Jacobian determinant) with the current velocity and temperature there: a few
``einsum`` over all elements at once, instead of one form evaluation per pair of local basis
functions (scikit-fem's assembly, which stays the reference in the tests). The matrix Newton
factorises is the free-DOF block (Dirichlet rows and columns removed) in the solver's
fill-reducing order; its CSC pattern (the Taylor-Hood element couplings) is built once per
mesh, every element entry has a precomputed place in its data array (entries in a Dirichlet
row or column go to one discarded slot), and a step's matrix is one ``bincount`` of the element
matrices onto that array: no sparse matrix is built, sliced or permuted per step, and the data
array is the matrix's own.

Only the scalar P2 basis is stored: the velocity's local functions are phi_(m, a) = s_m e_a
(scikit-fem's ElementVector numbers them 2 m + a), so with U, T the discrete velocity and
temperature the convective parts of the residual and the Jacobian (as in
:mod:`.discretisation`) are, for local scalar functions s_m, s_n and components a, c::

    R_u[m, a] = ((U . grad) U_a, s_m),            R_T[m] = (U . grad T, s_m)
    J_uu[(m, a), (n, c)] = delta_ac (U . grad s_n, s_m) + (s_n d_c U_a, s_m)
    J_Tu[m, (n, c)] = (s_n d_c T, s_m),          J_TT[m, n] = (U . grad s_n, s_m)

(the first term of J_uu is J_TT: computed once).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class PatternAssembly:
    """Residual and Jacobian of the convective terms of a :class:`TaylorHood` model, and the
    post-processing integrals, from the scalar P2 basis at the quadrature points.

    Parameters
    ----------
    model : TaylorHood
        Supplies the bases, the field index sets and the Ra-independent matrices.
    free_order : ndarray
        The global indices of the free DOFs in the order of the factorised matrix.
    """

    def __init__(self, model, free_order: np.ndarray):
        bu, bT = model.bu, model.bT
        N = model.N
        self.N = N
        self.pr = model.pr
        self.iu, self.ip, self.iT = model.iu, model.ip, model.iT
        # scalar P2 values and gradients at the quadrature points, stacked over the local
        # functions (the temperature basis keeps views of the stacks, not copies)
        self.s, self.ds = _stack_values(bT)                            # (6, e, q), (6, 2, e, q)
        self.dx = bT.dx                                                # weights x |det J|
        self.p1 = np.stack([np.asarray(f[0]) for f in model.bp.basis])  # P1 values (3, e, q)
        self.du = bu.element_dofs                                      # (12, e) in z[iu]
        self.dp = model.bp.element_dofs                                # (3, e) in z[ip]
        self.dT = bT.element_dofs                                      # (6, e) in z[iT]
        self.gu, self.gT = model.iu[self.du], model.iT[self.dT]        # global DOFs
        self.gp = model.ip[self.dp]
        # position of every global DOF in the free block (-1: Dirichlet)
        n = self.n_free = free_order.size
        self.rank = np.full(N, -1, dtype=np.int32)
        self.rank[free_order] = np.arange(n, dtype=np.int32)
        # the free block's pattern: every coupling of the element's 21 DOFs (the linear parts
        # are element couplings too), the pattern of E^T E for the element-DOF incidence E;
        # it is symmetric, so its CSR arrays are its CSC arrays
        g = self.rank[np.vstack([self.gu, self.gp, self.gT])]
        elem = np.broadcast_to(np.arange(g.shape[1]), g.shape)
        free = g >= 0
        E = sp.csr_matrix((np.ones(int(free.sum())), (elem[free], g[free])),
                          shape=(g.shape[1], n))
        P = (E.T @ E).tocsr()
        del E
        P.sort_indices()
        self.indptr = P.indptr.astype(np.int32)
        self.indices = P.indices.astype(np.int32)
        self.nnz = P.nnz
        del P
        # places of the element entries (test i, trial j, element e) of the blocks, as
        # :meth:`element_matrices` returns them
        self.places = tuple(self.place(r[:, None, :], c[None, :, :]).reshape(r.shape[0],
                                                                            c.shape[0], -1)
                            for r, c in self._blocks())
        B = model._B.tocoo()
        self.B_places, self.B_values = self.place(B.row, B.col), B.data.copy()

    def _blocks(self):
        """(test DOFs, trial DOFs) of the element blocks u-u, T-u, T-T, p-u, u-p."""
        gu, gp, gT = self.gu, self.gp, self.gT
        return (gu, gu), (gT, gu), (gT, gT), (gp, gu), (gu, gp)

    def place(self, rows, cols) -> np.ndarray:
        """Data positions of the global entries (rows, cols) in the free block (int32; the
        discarded slot ``nnz`` for a Dirichlet row or column)."""
        n = self.n_free
        # CSC keys col * n + row, increasing in the data order
        keys = np.repeat(np.arange(n, dtype=np.int64), np.diff(self.indptr)) * n + self.indices
        r, c = np.broadcast_arrays(self.rank[np.asarray(rows)], self.rank[np.asarray(cols)])
        r, c = r.ravel(), c.ravel()
        out = np.full(r.size, self.nnz, dtype=np.int32)
        ok = (r >= 0) & (c >= 0)
        out[ok] = np.searchsorted(keys, c[ok].astype(np.int64) * n + r[ok])
        return out

    def pattern_data(self, A) -> np.ndarray:
        """The free block of a global sparse matrix (within the element pattern) as data on
        the free pattern."""
        A = A.tocoo()
        return np.bincount(self.place(A.row, A.col), A.data, minlength=self.nnz + 1)[:-1]

    # ------------------------------------------------------------------ fields
    def fields(self, z):
        """U (2, e, q), grad U (2, 2, e, q) with [a, b] = d_b U_a, T and grad T at the points."""
        zu = z[self.iu][self.du].reshape(6, 2, -1)                     # [m, a, e]
        zT = z[self.iT][self.dT]                                       # [m, e]
        U = np.einsum("mae,meq->aeq", zu, self.s)
        dU = np.einsum("mae,mbeq->abeq", zu, self.ds)
        T = np.einsum("me,meq->eq", zT, self.s)
        dT = np.einsum("me,mbeq->beq", zT, self.ds)
        return U, dU, T, dT

    def _scatter_u(self, local):  # local[m, a, e] -> a vector over z[iu]
        return np.bincount(self.du.ravel(), local.reshape(12, -1).ravel(),
                           minlength=self.iu.size)

    def _scatter_T(self, local):  # local[m, e] -> a vector over z[iT]
        return np.bincount(self.dT.ravel(), local.ravel(), minlength=self.iT.size)

    def residual(self, z) -> np.ndarray:
        """The convective part of the residual (length N, zero off the u and T DOFs)."""
        U, dU, _, dT = self.fields(z)
        conv = np.einsum("abeq,beq->aeq", dU, U)                       # (U . grad) U
        adv = np.einsum("beq,beq->eq", U, dT)                          # U . grad T
        out = np.zeros(self.N)
        out[self.iu] = self._scatter_u(np.einsum("meq,aeq->mae", self.s, conv * self.dx))
        out[self.iT] = self._scatter_T(np.einsum("meq,eq->me", self.s, adv * self.dx))
        return out

    def element_matrices(self, z=None, fields=None, elements=slice(None)):
        """The element matrices of ``elements`` in the blocks of :meth:`_blocks`, rows the
        test functions: (12, 12, e), (6, 12, e), (6, 6, e), (3, 12, e), (12, 3, e).

        The linear part K (viscous Pr (grad u, grad v), -(p, div v), -(q, div u), conduction
        (grad T, grad s)) is computed here too, from the scalar stiffness S[m, n] =
        (grad s_n, grad s_m) and D[k, (n, c)] = (d_c s_n, q_k): recomputing it costs less
        than keeping it, the largest array of the model otherwise. With ``z`` the linearised
        convection at z is added (none: K alone). Plain einsum, written in place: no
        intermediate arrays.
        """
        s, ds, dx = self.s[:, elements], self.ds[:, :, elements], self.dx[elements]
        e = s.shape[1]
        S = np.einsum("mbeq,nbeq,eq->mne", ds, ds, dx)
        D = np.einsum("keq,nceq,eq->knce", self.p1[:, elements], ds, dx).reshape(3, 12, e)
        A_uu = np.zeros((6, 2, 6, 2, e))
        A_Tu = np.zeros((6, 6, 2, e))
        A_TT = S.copy()
        if z is not None:
            U, dU, _, dT = self.fields(z) if fields is None else fields
            U, dU, dT = U[:, elements], dU[:, :, elements], dT[:, elements]
            s_w = s * dx  # the test functions with the quadrature weights
            np.einsum("meq,neq,aceq->mance", s_w, s, dU, out=A_uu)
            np.einsum("meq,neq,ceq->mnce", s_w, s, dT, out=A_Tu)
            conv_TT = np.einsum("meq,beq,nbeq->mne", s_w, U, ds)
            A_TT += conv_TT
            A_uu[:, 0, :, 0] += conv_TT
            A_uu[:, 1, :, 1] += conv_TT
        A_uu[:, 0, :, 0] += self.pr * S
        A_uu[:, 1, :, 1] += self.pr * S
        return (A_uu.reshape(12, 12, e), A_Tu.reshape(6, 12, e), A_TT, -D,
                -D.transpose(1, 0, 2))

    def K_times(self, z) -> np.ndarray:
        """K z over every DOF (Dirichlet rows included: the unreduced residual), element by
        element."""
        S = np.einsum("mbeq,nbeq,eq->mne", self.ds, self.ds, self.dx)
        D = np.einsum("keq,nceq,eq->knce", self.p1, self.ds, self.dx)
        zu = z[self.iu][self.du].reshape(6, 2, -1)
        zp, zT = z[self.ip][self.dp], z[self.iT][self.dT]
        out = np.zeros(self.N)
        out[self.iu] = self._scatter_u(self.pr * np.einsum("mne,nae->mae", S, zu)
                                       - np.einsum("kmae,ke->mae", D, zp))
        out[self.ip] = np.bincount(self.dp.ravel(),
                                   -np.einsum("knce,nce->ke", D, zu).ravel(),
                                   minlength=self.ip.size)
        out[self.iT] = self._scatter_T(np.einsum("mne,ne->me", S, zT))
        return out

    def jacobian_data(self, z, b: float, shift: float = 0.0, mass=None,
                      chunk: int = 2048) -> np.ndarray:
        """Data of the free block of K - b B + the linearised convection at z (+ ``shift``
        times the pattern data ``mass``).

        The element matrices are added to the data in place (``np.add.at``, as fast as a
        ``bincount`` in NumPy 2 and without its full-size result) ``chunk`` elements at a
        time: the temporaries stay a few MB at any mesh size.
        """
        full = np.zeros(self.nnz + 1)  # the last slot takes the Dirichlet rows and columns
        fields = self.fields(z)
        n_el = self.s.shape[1]
        for e0 in range(0, n_el, chunk):
            sl = slice(e0, min(e0 + chunk, n_el))
            for block, places in zip(self.element_matrices(z, fields, sl), self.places):
                np.add.at(full, places[..., sl].ravel(), block.ravel())
        np.subtract.at(full, self.B_places, b * self.B_values)
        data = full[:-1]
        if mass is not None:
            data += shift * mass
        return data

    def free_block(self, data: np.ndarray) -> sp.csc_matrix:
        """The free-DOF block in ``free_order`` (CSC) with pattern data ``data`` (not
        copied)."""
        return sp.csc_matrix((data, self.indices, self.indptr), shape=(self.n_free,) * 2)

    def element_matrix(self, z=None) -> sp.csr_matrix:
        """The global (N x N) sum of the element matrices, K + the linearised convection at z
        (K alone without z), Dirichlet rows and columns included (the tests' comparison with
        the one-form assembly)."""
        e = self.gu.shape[1]
        rows, cols = zip(*[(np.broadcast_to(r[:, None, :], (r.shape[0], c.shape[0], e)).ravel(),
                            np.broadcast_to(c[None, :, :], (r.shape[0], c.shape[0], e)).ravel())
                           for r, c in self._blocks()])
        vals = np.concatenate([A.ravel() for A in self.element_matrices(z)])
        return sp.csr_matrix((vals, (np.concatenate(rows), np.concatenate(cols))),
                             shape=(self.N, self.N))

    # ------------------------------------------------------------------ post-processing
    def vorticity_load(self, z) -> np.ndarray:
        """(omega, s_m) over the temperature DOFs, omega = dv/dx - du/dy."""
        _, dU, _, _ = self.fields(z)
        return self._scatter_T(np.einsum("meq,eq->me", self.s, (dU[1, 0] - dU[0, 1]) * self.dx))

    def integral(self, z, integrand) -> float:
        """The cavity integral of ``integrand(U, dU, T, dT)`` (an (e, q) array) by the
        element quadrature."""
        return float(np.sum(integrand(*self.fields(z)) * self.dx))

    def vector_mass(self, scalar_mass) -> tuple:
        """(rows, cols, values) over z[iu] of the velocity mass, from the scalar P2 mass:
        M[(i, a), (j, c)] = delta_ac M_s[i, j]."""
        component = np.empty(self.iu.size, dtype=int)
        scalar = np.empty(self.iu.size, dtype=int)
        for a in (0, 1):
            component[self.du[a::2]] = a
            scalar[self.du[a::2]] = self.dT
        of = np.empty((self.iT.size, 2), dtype=int)
        of[scalar, component] = np.arange(self.iu.size)
        Ms = scalar_mass.tocoo()
        rows = np.concatenate([of[Ms.row, a] for a in (0, 1)])
        cols = np.concatenate([of[Ms.col, a] for a in (0, 1)])
        return rows, cols, np.concatenate([Ms.data, Ms.data])


def _stack_values(basis):
    """(values, gradients) of a scalar scikit-fem basis at its quadrature points, stacked
    over the local basis functions; the basis is given views of the stacks in place of its
    own arrays."""
    # scikit-fem: loaded by a run, not by listing the solvers
    from skfem.element import DiscreteField

    fields = [f[0] for f in basis.basis]
    values = np.stack([np.asarray(f) for f in fields])
    grads = np.stack([f.grad for f in fields])
    basis.basis = [(DiscreteField(values[k], grads[k], *f.astuple[2:]),)
                   for k, f in enumerate(fields)]
    return values, grads
