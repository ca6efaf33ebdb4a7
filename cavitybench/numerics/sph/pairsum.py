"""Compiled pair loops for particles that move: operator sums and the PPE matrix in CSR.

A Lagrangian solver rebuilds its pair list every step, so assembling general sparse matrices
for every operator (as the grid solver does once) would cost more than applying them. Here the
operators are applied straight from the pair arrays (grouped by target, ``indptr``), and only
the pressure Poisson matrix, which a Krylov solver needs, is assembled, directly into CSR
with duplicate columns (a mirror image whose source is also a neighbour) merged on the fly.

The pair weights themselves (kernel gradients, the kernel-gradient correction, the
Cleary-Monaghan weights) are the shared formulas of :mod:`cavitybench.numerics.sph.operators`.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp


@numba.njit(cache=True)
def quintic_dw(q):
    """w'(q) of the quintic spline (:class:`cavitybench.numerics.sph.kernels.QuinticSpline`), loop form."""
    out = np.empty(q.size)
    for k in range(q.size):
        x = q[k]
        v = 0.0
        if x < 3.0:
            v = (3.0 - x) ** 4
            if x < 2.0:
                v -= 6.0 * (2.0 - x) ** 4
                if x < 1.0:
                    v += 15.0 * (1.0 - x) ** 4
        out[k] = -5.0 * v
    return out


@numba.njit(cache=True)
def difference_sum(indptr, j, w, f_src, f_tgt):
    """out_i = sum_k w_k (f_src[j_k] - f_tgt[i]) over the pairs k of target i."""
    n = indptr.size - 1
    out = np.zeros(n)
    for i in range(n):
        acc = 0.0
        fi = f_tgt[i]
        for k in range(indptr[i], indptr[i + 1]):
            acc += w[k] * (f_src[j[k]] - fi)
        out[i] = acc
    return out


@numba.njit(cache=True)
def plain_sum(indptr, w):
    """out_i = sum_k w_k over the pairs k of target i."""
    n = indptr.size - 1
    out = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            acc += w[k]
        out[i] = acc
    return out


@numba.njit(cache=True)
def correction_inverse(indptr, gx, gy, dx, dy, V):
    """Eq. (59) per target: L_i^{-1} with L_i[a, b] = sum_j V_j d_a W_ij (r_j - r_i)_b
    (r_j - r_i = -r_ij), inverted in closed form. Returns (n, 2, 2) and the first target
    whose L_i is singular or non-finite (-1: none)."""
    n = indptr.size - 1
    out = np.empty((n, 2, 2))
    bad = -1
    for i in range(n):
        a00 = a01 = a10 = a11 = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            a00 -= V[k] * gx[k] * dx[k]
            a01 -= V[k] * gx[k] * dy[k]
            a10 -= V[k] * gy[k] * dx[k]
            a11 -= V[k] * gy[k] * dy[k]
        det = a00 * a11 - a01 * a10
        if not (np.isfinite(det) and abs(det) > 1e-300):
            if bad < 0:
                bad = i
            det = 1.0
        out[i, 0, 0] = a11 / det
        out[i, 0, 1] = -a01 / det
        out[i, 1, 0] = -a10 / det
        out[i, 1, 1] = a00 / det
    return out, bad


@numba.njit(cache=True)
def apply_row_matrices(indptr, M, gx, gy):
    """(cx, cy)_k = M_i (gx, gy)_k for every pair k of target i."""
    n = indptr.size - 1
    cx = np.empty(gx.size)
    cy = np.empty(gx.size)
    for i in range(n):
        m00, m01, m10, m11 = M[i, 0, 0], M[i, 0, 1], M[i, 1, 0], M[i, 1, 1]
        for k in range(indptr[i], indptr[i + 1]):
            cx[k] = m00 * gx[k] + m01 * gy[k]
            cy[k] = m10 * gx[k] + m11 * gy[k]
    return cx, cy


@numba.njit(cache=True)
def _laplacian_csr(indptr, j, w, column_of_source, pin):
    n = indptr.size - 1
    nnz = indptr[n] + n
    out_ptr = np.zeros(n + 1, np.int64)
    out_idx = np.empty(nnz, np.int64)
    out_val = np.empty(nnz)
    where = np.full(n, -1, np.int64)
    pos = 0
    for i in range(n):
        row_start = pos
        diag = pos
        out_idx[pos] = i
        out_val[pos] = 0.0
        where[i] = pos
        pos += 1
        if i == pin:
            out_val[diag] = 1.0
            out_ptr[i + 1] = pos
            continue
        for k in range(indptr[i], indptr[i + 1]):
            c = column_of_source[j[k]]
            if c == i:
                continue  # a self image: w (f_i - f_i) = 0, only the affine part remains
            out_val[diag] += w[k]
            if c == pin:
                continue  # f_pin = 0
            q = where[c]
            if q >= row_start:
                out_val[q] -= w[k]
            else:
                where[c] = pos
                out_idx[pos] = c
                out_val[pos] = -w[k]
                pos += 1
        out_ptr[i + 1] = pos
    return out_ptr, out_idx[:pos].copy(), out_val[:pos].copy()


def negative_laplacian_matrix(indptr, j, w, column_of_source, pin: int = -1) -> sp.csr_matrix:
    """The matrix M of ``(M f)_i = sum_k w_k (f_i - f_col(j_k))`` (minus the pair Laplacian).

    Parameters
    ----------
    indptr, j : arrays
        Pairs grouped by target.
    w : (n_pairs,) array
        Non-negative weights (Cleary-Monaghan); M is then symmetric positive semi-definite
        whenever w is symmetric under the mirror reflection, with the constants as null space.
    column_of_source : (n_sources,) int array
        The unknown each source carries: itself for a particle, the mirrored particle for a
        ghost (the affine part of the ghost rule is the caller's right-hand side).
    pin : int
        The unknown fixed at 0 to remove the null space: its row becomes the identity and its
        column is dropped (value 0), which keeps M symmetric. -1: no pin.
    """
    n = indptr.size - 1
    ptr, idx, val = _laplacian_csr(np.asarray(indptr, np.int64), np.asarray(j, np.int64),
                                   np.asarray(w, float), np.asarray(column_of_source, np.int64),
                                   int(pin))
    return sp.csr_matrix((val, idx, ptr), shape=(n, n))
