"""Vectorised assembly of the FEM Newton system on a pattern built once per mesh.

The convective terms are quadratic in the state, so their element matrices are fixed
contractions of precomputed basis values (P2 values and gradients at the quadrature points,
weights with the Jacobian determinant) with the current velocity and temperature there: a few
``einsum`` over all elements at once, instead of one form evaluation per pair of local basis
functions (scikit-fem's assembly, which stays the reference in the tests). Every element entry
has a precomputed place in the data array of one global pattern (the Taylor-Hood element
couplings), and the free-DOF block that Newton factorises is read off that array through a
fixed selection, already in the solver's fill-reducing order: no sparse matrix is built,
sliced or permuted per step.

With U, T the discrete velocity and temperature and (phi, s) the P2 velocity and temperature
basis functions, the convective parts of the residual and the Jacobian are (as in
:mod:`.discretisation`)::

    R_u[i] = ((U . grad) U, phi_i),          R_T[i] = (U . grad T, s_i)
    J_uu[i, j] = ((U . grad) phi_j + (phi_j . grad) U, phi_i)
    J_Tu[i, j] = (phi_j . grad T, s_i),       J_TT[i, j] = (U . grad s_j, s_i)
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


class ConvectionAssembly:
    """Residual and Jacobian of the convective terms of a :class:`TaylorHood` model.

    Parameters
    ----------
    model : TaylorHood
        Supplies the bases, the field index sets and the Ra-independent matrices.
    free_order : ndarray
        The global indices of the free DOFs in the order of the factorised matrix.
    """

    def __init__(self, model, free_order: np.ndarray):
        bu, bT = model.bu, model.bT
        N = model.basis.N
        self.N = N
        self.iu, self.iT = model.iu, model.iT
        dx = bu.dx  # (elements, points): quadrature weights times |det J|
        # basis values at the quadrature points, stacked over the local functions
        self.phi = np.stack([f[0].value for f in bu.basis])           # (12, 2, e, q)
        self.dphi = np.stack([f[0].grad for f in bu.basis])           # (12, 2, 2, e, q)
        self.s = np.stack([f[0].value for f in bT.basis])             # (6, e, q)
        self.ds = np.stack([f[0].grad for f in bT.basis])             # (6, 2, e, q)
        self.phi_w = self.phi * dx                                      # test functions
        self.s_w = self.s * dx
        self.du = bu.element_dofs                                      # (12, e) in z[iu]
        self.dT = bT.element_dofs                                      # (6, e) in z[iT]
        gu, gT = model.iu[self.du], model.iT[self.dT]                  # global DOFs
        # the global pattern: every coupling of the composite element (the linear parts are
        # element couplings too), from the element-DOF incidence E as the pattern of E^T E,
        # whose CSR order is the order of the keys row * N + col
        g = model.basis.element_dofs                                   # (21, e)
        n_el = g.shape[1]
        E = sp.csr_matrix((np.ones(g.size), (np.repeat(np.arange(n_el), g.shape[0]),
                                              g.T.ravel())), shape=(n_el, N))
        P = (E.T @ E).tocsr()
        P.sort_indices()
        self.keys = np.repeat(np.arange(N, dtype=np.int64), np.diff(P.indptr)) * N + P.indices
        del E, P
        def place(rows, cols):
            return np.searchsorted(self.keys, (rows * N + cols).ravel())
        # places of the element entries (test i, trial j, element e) in the pattern's data
        self.p_uu = place(gu[:, None, :], gu[None, :, :])
        self.p_Tu = place(gT[:, None, :], gu[None, :, :])
        self.p_TT = place(gT[:, None, :], gT[None, :, :])
        K, B = model._K.tocoo(), model._B.tocoo()
        self.K_data = np.bincount(place(K.row, K.col), K.data, minlength=self.keys.size)
        self.B_data = np.bincount(place(B.row, B.col), B.data, minlength=self.keys.size)
        # the free block in ``free_order``, as a CSC matrix of fixed structure
        rank = np.full(N, -1)
        rank[free_order] = np.arange(free_order.size)
        r, c = rank[self.keys // N], rank[self.keys % N]
        keep = np.flatnonzero((r >= 0) & (c >= 0))
        by_col = np.lexsort((r[keep], c[keep]))
        self.select = keep[by_col]
        self.indices = r[self.select].astype(np.int32)
        self.indptr = np.searchsorted(c[self.select], np.arange(free_order.size + 1)).astype(
            np.int32)
        self.n_free = free_order.size

    # ------------------------------------------------------------------ fields
    def _fields(self, z):
        zu, zT = z[self.iu][self.du], z[self.iT][self.dT]              # (12, e), (6, e)
        U = np.einsum("ke,kaeq->aeq", zu, self.phi)
        dU = np.einsum("ke,kabeq->abeq", zu, self.dphi)
        dT = np.einsum("ke,kbeq->beq", zT, self.ds)
        return U, dU, dT

    def residual(self, z) -> np.ndarray:
        """The convective part of the residual (length N, zero off the u and T DOFs)."""
        U, dU, dT = self._fields(z)
        conv = np.einsum("abeq,beq->aeq", dU, U)                       # (U . grad) U
        adv = np.einsum("beq,beq->eq", U, dT)                          # U . grad T
        out = np.zeros(self.N)
        out[self.iu] = np.bincount(self.du.ravel(), np.einsum("iaeq,aeq->ie", self.phi_w,
                                                                 conv).ravel(),
                                   minlength=self.iu.size)
        out[self.iT] = np.bincount(self.dT.ravel(), np.einsum("ieq,eq->ie", self.s_w,
                                                                adv).ravel(),
                                   minlength=self.iT.size)
        return out

    def jacobian_data(self, z, b: float) -> np.ndarray:
        """Data of K - b B + the linearised convection at z, on the global pattern."""
        U, dU, dT = self._fields(z)
        # (U . grad) phi_j and (phi_j . grad) U at the points: (12, 2, e, q) each
        trial = (np.einsum("jabeq,beq->jaeq", self.dphi, U)
                 + np.einsum("abeq,jbeq->jaeq", dU, self.phi))
        A_uu = np.einsum("iaeq,jaeq->ije", self.phi_w, trial)
        A_Tu = np.einsum("ieq,jbeq,beq->ije", self.s_w, self.phi, dT, optimize=True)
        A_TT = np.einsum("ieq,jbeq,beq->ije", self.s_w, self.ds, U, optimize=True)
        data = self.K_data - b * self.B_data
        n = data.size
        data = data + np.bincount(self.p_uu, A_uu.ravel(), minlength=n)
        data += np.bincount(self.p_Tu, A_Tu.ravel(), minlength=n)
        data += np.bincount(self.p_TT, A_TT.ravel(), minlength=n)
        return data

    def matrix(self, data: np.ndarray) -> sp.csr_matrix:
        """The global matrix (N x N, CSR) of pattern data ``data``."""
        N = self.N
        return sp.csr_matrix((data, (self.keys // N, self.keys % N)), shape=(N, N))

    def free_block(self, data: np.ndarray) -> sp.csc_matrix:
        """The free-DOF block of the pattern data ``data``, in ``free_order`` (CSC)."""
        return sp.csc_matrix((data[self.select], self.indices, self.indptr),
                             shape=(self.n_free, self.n_free))
