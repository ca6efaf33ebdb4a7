"""SPH operators assembled from a pair list straight into CSR matrices.

With particle volumes V_j = m_j / rho_j (constant density), the seed's operators are:

- gradient, eq. (32):  (grad f)_i = sum_j V_j (f_j - f_i) grad_i W_ij
- divergence, eq. (34): (div f)_i = sum_j V_j (f_j - f_i) . grad_i W_ij
- approximate (Cleary-Monaghan) Laplacian, eq. (37):
  (lap f)_i = sum_j 2 V_j (r_ij . grad_i W_ij) / (|r_ij|^2 + eta^2) (f_i - f_j)
- the kernel Laplacian, eq. (36): (lap f)_i = sum_j V_j f_j lap W_ij (self term included)
- kernel-gradient correction, eqs. (58)-(59): grad W~_ij = L_i^{-1} grad_i W_ij with
  L_i = sum_j V_j grad_i W_ij (x) (r_j - r_i), the form that makes the corrected gradient exact
  for linear fields (the seed prints the transpose; on a lattice the two coincide).

Sources j are the particles and their mirror images (:mod:`.ghosts`). A raw operator acts on
the stacked values [particles; ghosts]; :meth:`ParticleOperators.with_mirror` folds the ghost
columns in through a :class:`~cavitybench.numerics.sph.ghosts.MirrorMap`, leaving a square matrix on the
particles plus a constant vector (and, for the buoyant pressure rule, a matrix acting on T).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .ghosts import GhostSet, MirrorMap
from .kernels import QuinticSpline


@dataclass
class PairList:
    """Pairs (i target, j source) within the support, with r_ij = r_i - r_j and |r_ij|."""

    i: np.ndarray
    j: np.ndarray
    dx: np.ndarray
    dy: np.ndarray
    r: np.ndarray
    n_targets: int
    n_sources: int


def pair_list(targets: np.ndarray, sources: np.ndarray, radius: float,
              include_self: bool = False) -> PairList:
    """All (target, source) pairs closer than ``radius`` (k-d tree; no Python loop per particle).

    Pairs at zero distance (a target and itself) are dropped unless ``include_self``.
    """
    tt, ts = cKDTree(targets), cKDTree(sources)
    coo = tt.sparse_distance_matrix(ts, radius, output_type="coo_matrix")
    i, j = coo.row.astype(np.int64), coo.col.astype(np.int64)
    dx = targets[i, 0] - sources[j, 0]
    dy = targets[i, 1] - sources[j, 1]
    r = np.hypot(dx, dy)
    if include_self:
        n = min(targets.shape[0], sources.shape[0])
        self_i = np.arange(n)
        same = np.all(targets[:n] == sources[:n], axis=1)
        extra = self_i[same]
        have = set(zip(i[r == 0].tolist(), j[r == 0].tolist()))
        extra = np.array([k for k in extra if (k, k) not in have], dtype=np.int64)
        i = np.concatenate([i, extra])
        j = np.concatenate([j, extra])
        dx = np.concatenate([dx, np.zeros(extra.size)])
        dy = np.concatenate([dy, np.zeros(extra.size)])
        r = np.concatenate([r, np.zeros(extra.size)])
    else:
        keep = r > 0
        i, j, dx, dy, r = i[keep], j[keep], dx[keep], dy[keep], r[keep]
    order = np.lexsort((j, i))
    return PairList(i[order], j[order], dx[order], dy[order], r[order],
                    targets.shape[0], sources.shape[0])


def row_pointer(pairs: PairList) -> np.ndarray:
    """CSR row pointer of a pair list grouped by target (``pairs.indptr`` when it has one)."""
    ptr = getattr(pairs, "indptr", None)
    if ptr is None:
        ptr = np.searchsorted(pairs.i, np.arange(pairs.n_targets + 1)).astype(np.int64)
        pairs.indptr = ptr
    return ptr


def kernel_gradients(pairs: PairList, kernel: QuinticSpline):
    """grad_i W_ij = W'(r) r_ij / r for every pair."""
    dw = kernel.dwdr(pairs.r)
    return dw * pairs.dx / pairs.r, dw * pairs.dy / pairs.r


def gradient_correction(pairs: PairList, gx, gy, V, n: int) -> np.ndarray:
    """L_i^{-1}, eq. (59): L_i[a, b] = sum_j V_j d_a W_ij (r_j - r_i)_b (r_j - r_i = -r_ij).

    Raises numpy.linalg.LinAlgError where an L_i is singular (particles on a line).
    """
    from .pairsum import correction_inverse  # numba: compiled on first use

    V = np.broadcast_to(np.asarray(V, float), pairs.r.shape)
    Linv, bad = correction_inverse(row_pointer(pairs), gx, gy, pairs.dx, pairs.dy,
                                   np.ascontiguousarray(V))
    if bad >= 0:
        raise np.linalg.LinAlgError(f"singular kernel-gradient correction at particle {bad}")
    return Linv


def apply_correction(pairs: PairList, Linv, gx, gy):
    """Eq. (58): grad W~_ij = L_i^{-1} grad_i W_ij."""
    from .pairsum import apply_row_matrices  # numba: compiled on first use

    return apply_row_matrices(row_pointer(pairs), Linv, gx, gy)


def cleary_monaghan_weights(pairs: PairList, gx, gy, V, eta_h: float):
    """Eq. (37) as weights of (f_j - f_i): w_ij = -2 V_j r_ij . grad_i W_ij / (r^2 + eta^2).

    Non-negative for the uncorrected kernel gradient (r . grad W = r W' <= 0).
    """
    rdotg = pairs.dx * gx + pairs.dy * gy
    return -2.0 * V * rdotg / (pairs.r**2 + eta_h**2)


class ParticleOperators:
    """The seed's SPH operators on a particle set with mirror images.

    Parameters
    ----------
    positions : (n, 2) array
        Particle positions (the targets; also the first n sources).
    volumes : (n,) array
        Particle volumes V = m / rho (ghosts take their source's volume).
    kernel : QuinticSpline
    ghosts : GhostSet, optional
    laplacian : {"cleary_monaghan", "kernel"}
        Eq. (37) or eq. (36).
    eta : float
        eta / h in eq. (37) (eta^2 = (eta h)^2 guards the zero denominator).
    kernel_gradient_correction : bool
        Apply eqs. (58)-(59) to every kernel gradient (gradient, divergence and, through
        r . grad W, the Cleary-Monaghan Laplacian).
    """

    def __init__(self, positions, volumes, kernel: QuinticSpline, ghosts: GhostSet | None = None,
                 laplacian: str = "cleary_monaghan", eta: float = 1e-3,
                 kernel_gradient_correction: bool = False):
        self.positions = np.asarray(positions, dtype=float)
        self.n = self.positions.shape[0]
        self.ghosts = ghosts
        m = 0 if ghosts is None else ghosts.size
        self.m = m
        sources = self.positions if ghosts is None else np.vstack([self.positions,
                                                                    ghosts.positions])
        vol = np.asarray(volumes, dtype=float)
        self.source_volumes = vol if ghosts is None else np.concatenate([vol, vol[ghosts.source]])
        self.kernel = kernel
        self.pairs = pair_list(self.positions, sources, kernel.support)
        p = self.pairs
        gx, gy = kernel_gradients(p, kernel)
        V = self.source_volumes[p.j]
        self.correction = None
        if kernel_gradient_correction:
            self.correction = gradient_correction(p, gx, gy, V, self.n)
            gx, gy = apply_correction(p, self.correction, gx, gy)
        shape = (self.n, self.n + m)
        self.Gx_raw = self._difference_matrix(V * gx, shape)
        self.Gy_raw = self._difference_matrix(V * gy, shape)
        h = kernel.h
        if laplacian == "cleary_monaghan":
            self.L_raw = self._difference_matrix(cleary_monaghan_weights(p, gx, gy, V, eta * h),
                                                 shape)
        elif laplacian == "kernel":
            vals = V * kernel.laplacian(p.r)
            diag_self = vol * kernel.laplacian(np.zeros(self.n))
            M = sp.csr_matrix((vals, (p.i, p.j)), shape=shape)
            self.L_raw = (M + sp.csr_matrix((diag_self, (np.arange(self.n), np.arange(self.n))),
                                            shape=shape)).tocsr()
        else:
            raise ValueError(f"laplacian must be 'cleary_monaghan' or 'kernel', not {laplacian!r}")

    def _difference_matrix(self, w, shape) -> sp.csr_matrix:
        """sum_j w_ij (f_j - f_i) as a matrix: off-diagonal w_ij, diagonal -sum_j w_ij."""
        p = self.pairs
        off = sp.csr_matrix((w, (p.i, p.j)), shape=shape)
        diag = np.bincount(p.i, w, minlength=self.n)
        return (off - sp.csr_matrix((diag, (np.arange(self.n), np.arange(self.n))),
                                    shape=shape)).tocsr()

    def kernel_sum(self) -> np.ndarray:
        """sum_j V_j W_ij over particles and ghosts (self included): 1 on a full lattice."""
        p = self.pairs
        w = self.kernel.value(p.r) * self.source_volumes[p.j]
        return np.bincount(p.i, w, minlength=self.n) + self.source_volumes[:self.n] * \
            self.kernel.value(0.0)

    def with_mirror(self, raw: sp.csr_matrix, mirror: MirrorMap | None):
        """Fold the ghost columns of a raw operator in: ``op(f) = A f + b (+ A_T T)``."""
        raw = raw.tocsc()
        A = raw[:, :self.n]
        if mirror is None or self.m == 0:
            return A.tocsr(), np.zeros(self.n), None
        RG = raw[:, self.n:]
        A = (A + RG @ mirror.S).tocsr()
        b = RG @ mirror.c
        A_T = None if mirror.S_T is None else (RG @ mirror.S_T).tocsr()
        return A, b, A_T
