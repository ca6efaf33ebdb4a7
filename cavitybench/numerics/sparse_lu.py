"""Sparse LU factorisation with a fill-reducing ordering of grid unknowns.

SuperLU (SciPy) chooses its column ordering itself (COLAMD by default), which on the saddle-
point Jacobians of the monolithic solvers fills badly. Unknowns that live on the nodes of a
tensor grid have a better ordering for free: geometric nested dissection (George 1973), with
the factors computed in SuperLU's symmetric mode on the symmetrically permuted matrix, so the
ordering is kept and pivots come from the diagonal. One ordering serves every matrix with the
same pattern (every Newton step, every continuation stage).
"""

from __future__ import annotations

import numpy as np

__all__ = ["grid_nested_dissection", "factorise_ordered", "SymmetricOrderLU"]


def grid_nested_dissection(nx: int, ny: int, width: int = 2, leaf: int = 16,
                           stride: int = 1) -> np.ndarray:
    """Node order of an nx x ny grid (node i ny + j) by geometric nested dissection.

    The grid is bisected across its longer side by a separator ``width`` node lines wide,
    each half ordered recursively, the separator last; blocks of at most ``leaf`` nodes are
    taken whole (George 1973, SIAM J. Numer. Anal. 10, 345-363). ``stride`` > 1 puts every
    separator on a line whose index is a multiple of ``stride``: the node grid of P2 elements
    (vertices at even indices, mid-edge nodes between) is cut by one vertex line, since no
    element holds nodes on both sides of it.

    Measured on the grid-ISPH compact-stencil preconditioner (fields interleaved per node,
    SuperLU in symmetric mode, ``width`` 2): at 81^2 10.0M nonzeros in L + U against COLAMD's
    12.4M, at 161^2 44.6M against 66.4M (3.0 s against 6.1 s a factorisation); separators one
    node wide gave 34M at 81^2 there (its stencil reaches two nodes).
    """
    out = []

    def block(i0, i1, j0, j1):
        i, j = np.meshgrid(np.arange(i0, i1), np.arange(j0, j1), indexing="ij")
        out.append((i * ny + j).ravel())

    def cut(lo, size):
        m = lo + (size - width) // 2
        return m + (-m) % stride

    def split(i0, i1, j0, j1):
        ni, nj = i1 - i0, j1 - j0
        if ni * nj <= leaf or max(ni, nj) <= width + 2 * stride:
            block(i0, i1, j0, j1)
        elif ni >= nj:
            m = cut(i0, ni)
            split(i0, m, j0, j1)
            split(m + width, i1, j0, j1)
            block(m, m + width, j0, j1)
        else:
            m = cut(j0, nj)
            split(i0, i1, j0, m)
            split(i0, i1, m + width, j1)
            block(i0, i1, m, m + width)

    split(0, nx, 0, ny)
    return np.concatenate(out)


class SymmetricOrderLU:
    """SuperLU factors of a matrix already in its fill-reducing order (``solve`` as SuperLU's).

    The matrix is factorised with the NATURAL column order in SymmetricMode: a diagonal
    pivot is taken when its magnitude is at least ``pivot_threshold`` times the largest in its
    column (0: whenever it is non-zero; a zero diagonal falls back to partial pivoting).
    """

    def __init__(self, A, pivot_threshold: float = 0.0):
        # SciPy loads on first use (start-up: tests/test_startup.py)
        import scipy.sparse.linalg as spla

        self._lu = spla.splu(A, permc_spec="NATURAL", diag_pivot_thresh=pivot_threshold,
                             options={"SymmetricMode": True})

    @property
    def fill(self) -> int:
        """Nonzeros in L + U (builds both as SciPy matrices: as much memory as the factors)."""
        return int(self._lu.L.nnz + self._lu.U.nnz)

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self._lu.solve(b)


def factorise_ordered(A, perm: np.ndarray, pivot_threshold: float = 0.01):
    """A solve function for A x = b from the factors of A[perm][:, perm] (symmetric mode);
    it takes and returns vectors in A's own order."""
    lu = SymmetricOrderLU(A.tocsr()[perm][:, perm].tocsc(), pivot_threshold)

    def solve(v):
        out = np.empty_like(v)
        out[perm] = lu.solve(v[perm])
        return out
    return solve
