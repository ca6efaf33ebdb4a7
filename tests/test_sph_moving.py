"""Shared SPH numerics for moving particles: neighbour search, pair sums, PPE assembly,
operators on a perturbed lattice (with and without the kernel-gradient correction),
moment-corrected interpolation and particle shifting."""

import numpy as np
import pytest
import scipy.sparse as sp

from cavitybench.numerics.sph import Box, ParticleOperators, QuinticSpline, make_ghosts, pair_list
from cavitybench.numerics.sph.interpolation import moment_corrected
from cavitybench.numerics.sph.neighbours import cell_pair_list
from cavitybench.numerics.sph.operators import (apply_correction, cleary_monaghan_weights,
                                                gradient_correction, kernel_gradients, row_pointer)
from cavitybench.numerics.sph.pairsum import difference_sum, negative_laplacian_matrix
from cavitybench.numerics.sph.shifting import fickian_shift

N = 30
DX = 1.0 / N


def lattice(perturbation=0.0, seed=1):
    x = (np.arange(N) + 0.5) * DX
    X, Y = np.meshgrid(x, x, indexing="ij")
    pos = np.column_stack([X.ravel(), Y.ravel()])
    rng = np.random.default_rng(seed)
    return pos + perturbation * DX * rng.uniform(-1, 1, pos.shape)


def interior(pos):
    """Particles whose whole support lies inside the lattice (no truncation)."""
    return np.all((pos > 3.5 * DX) & (pos < 1 - 3.5 * DX), axis=1)


def test_cell_list_finds_the_kd_tree_pairs():
    pos = lattice(0.3)
    ghosts = make_ghosts(pos, Box(), 3 * DX)
    sources = np.vstack([pos, ghosts.positions])
    a = cell_pair_list(pos, sources, 3 * DX)
    b = pair_list(pos, sources, 3 * DX)
    assert set(zip(a.i.tolist(), a.j.tolist())) == set(zip(b.i.tolist(), b.j.tolist()))
    ptr = a.indptr
    assert np.all(np.diff(a.i) >= 0) and np.array_equal(ptr, row_pointer(b))
    assert np.allclose(np.hypot(a.dx, a.dy), a.r)


def test_pair_sums_equal_the_shared_sparse_operators():
    """The pair loops of the Lagrangian solver and the CSR operators of the grid solver are
    the same operators (one set of pair weights)."""
    pos = lattice(0.2)
    k = QuinticSpline(DX)
    ops = ParticleOperators(pos, np.full(pos.shape[0], DX * DX), k)
    P = cell_pair_list(pos, pos, k.support)
    gx, gy = kernel_gradients(P, k)
    f = np.sin(3 * pos[:, 0]) * np.cos(2 * pos[:, 1])
    ind = row_pointer(P)
    V = DX * DX
    assert np.allclose(difference_sum(ind, P.j, V * gx, f, f), ops.Gx_raw @ f, atol=1e-10)
    assert np.allclose(difference_sum(ind, P.j, cleary_monaghan_weights(P, gx, gy, V, 1e-3 * DX),
                                      f, f), ops.L_raw @ f, atol=1e-8)


# Stated error bounds on the lattice perturbed by up to 20 % of dx (interior particles, h = dx).
# Measured: raw gradient of a linear field 0.70 (35 % of |grad f|), corrected 8e-15;
# corrected gradient of the quadratic 1.6e-2; Cleary-Monaghan Laplacian of the linear field 63
# (it is not consistent on disordered particles: shifting must keep the disorder small).
@pytest.mark.parametrize("perturbation", [0.0, 0.2])
def test_gradient_on_a_perturbed_lattice(perturbation):
    pos = lattice(perturbation)
    k = QuinticSpline(DX)
    P = cell_pair_list(pos, pos, k.support)
    ind = row_pointer(P)
    gx, gy = kernel_gradients(P, k)
    V = DX * DX
    Linv = gradient_correction(P, gx, gy, np.full(P.j.size, V), pos.shape[0])
    cx, cy = apply_correction(P, Linv, gx, gy)
    inner = interior(pos)
    lin = 2 * pos[:, 0] + 3 * pos[:, 1]
    quad = pos[:, 0] ** 2 + pos[:, 0] * pos[:, 1] + 2 * pos[:, 1] ** 2
    dquad = 2 * pos[:, 0] + pos[:, 1]
    err_corr_lin = np.abs(difference_sum(ind, P.j, V * cx, lin, lin) - 2)[inner].max()
    err_corr_quad = np.abs(difference_sum(ind, P.j, V * cx, quad, quad) - dquad)[inner].max()
    err_raw_lin = np.abs(difference_sum(ind, P.j, V * gx, lin, lin) - 2)[inner].max()
    assert err_corr_lin < 1e-10  # exact for linear fields, whatever the disorder
    assert err_corr_quad < (1e-10 if perturbation == 0 else 0.03)
    if perturbation == 0:
        assert err_raw_lin < 3e-3  # the lattice factor L_11 = 1 + 8e-4
    else:
        assert 0.1 < err_raw_lin < 1.0  # the uncorrected gradient is not consistent


def test_cleary_monaghan_laplacian_lattice_exact_disorder_inconsistent():
    k = QuinticSpline(DX)
    for perturbation, bound_quad in ((0.0, 1e-2), (0.1, None)):
        pos = lattice(perturbation)
        P = cell_pair_list(pos, pos, k.support)
        gx, gy = kernel_gradients(P, k)
        w = cleary_monaghan_weights(P, gx, gy, DX * DX, 1e-3 * DX)
        quad = pos[:, 0] ** 2 + pos[:, 0] * pos[:, 1] + 2 * pos[:, 1] ** 2
        lin = 2 * pos[:, 0] + 3 * pos[:, 1]
        ind = row_pointer(P)
        inner = interior(pos)
        e_lin = np.abs(difference_sum(ind, P.j, w, lin, lin))[inner].max()
        e_quad = np.abs(difference_sum(ind, P.j, w, quad, quad) - 6.0)[inner].max()
        if bound_quad is not None:
            assert e_lin < 1e-9 and e_quad < bound_quad
        else:
            assert e_lin > 1.0  # documents the known inconsistency (measured 30)


def test_ppe_matrix_matches_scipy_assembly_and_is_spd_when_pinned():
    pos = lattice(0.2)
    k = QuinticSpline(DX)
    ghosts = make_ghosts(pos, Box(), k.support)
    sources = np.vstack([pos, ghosts.positions])
    P = cell_pair_list(pos, sources, k.support)
    gx, gy = kernel_gradients(P, k)
    w = cleary_monaghan_weights(P, gx, gy, DX * DX, 1e-3 * DX)
    n = pos.shape[0]
    col = np.concatenate([np.arange(n), ghosts.source])
    M = negative_laplacian_matrix(P.indptr, P.j, w, col)
    c = col[P.j]
    ref = sp.csr_matrix((-w, (P.i, c)), shape=(n, n)) + sp.diags(np.bincount(P.i, w, minlength=n))
    assert abs(M - ref).max() < 1e-9 * abs(ref).max()
    assert np.allclose(M @ np.ones(n), 0, atol=1e-8 * abs(ref).max())  # constants: null space
    assert abs(M - M.T).max() < 1e-9 * abs(M).max()  # mirror images keep it symmetric
    Mp = negative_laplacian_matrix(P.indptr, P.j, w, col, pin=7).toarray()
    assert np.allclose(Mp, Mp.T) and Mp[7, 7] == 1.0 and np.count_nonzero(Mp[7]) == 1
    assert np.linalg.eigvalsh(Mp).min() > 0


def test_moment_corrected_interpolation_exact_for_linear_fields_at_walls():
    pos = lattice(0.2)
    k = QuinticSpline(DX)
    ghosts = make_ghosts(pos, Box(), k.support)
    sources = np.vstack([pos, ghosts.positions])
    tmap = ghosts.temperature_map({1: 1.0, 2: 0.0, 4: None, 8: None})
    T = 1.0 - pos[:, 0]
    vals = np.concatenate([T, tmap.S @ T + tmap.c])
    pts = np.array([[0.0, 0.3], [1.0, 0.7], [0.5, 0.0], [0.5, 0.5], [0.0, 0.0]])
    out = moment_corrected(pts, sources, np.full(sources.shape[0], DX * DX), k, {"T": vals})
    f, fx, fy = out["T"]
    assert np.allclose(f, 1 - pts[:, 0], atol=1e-12)
    assert np.allclose(fx, -1.0, atol=1e-10) and np.allclose(fy, 0.0, atol=1e-10)


def test_shifting_is_zero_on_the_lattice_and_reduces_disorder():
    k = QuinticSpline(DX)

    def spread(pos):
        ghosts = make_ghosts(pos, Box(), k.support)
        P = cell_pair_list(pos, np.vstack([pos, ghosts.positions]), k.support)
        return P, np.std(np.minimum.reduceat(P.r, P.indptr[:-1])) / DX

    pos = lattice(0.0)
    P, _ = spread(pos)
    gx, gy = kernel_gradients(P, k)
    dr = fickian_shift(P.indptr, DX * DX * gx, DX * DX * gy, np.ones(pos.shape[0]), DX, 1e-3,
                       2.0, 0.1, 0.1 * DX)
    assert np.abs(dr).max() < 1e-12
    pos = lattice(0.3)
    _, s0 = spread(pos)
    for _ in range(50):
        P, _ = spread(pos)
        gx, gy = kernel_gradients(P, k)
        dr = fickian_shift(P.indptr, DX * DX * gx, DX * DX * gy, np.ones(pos.shape[0]), DX,
                           0.1 * DX, 2.0, 0.0, 0.1 * DX)
        assert np.hypot(dr[:, 0], dr[:, 1]).max() <= 0.1 * DX * (1 + 1e-12)  # the cap
        pos = pos + dr
    _, s1 = spread(pos)
    assert s1 < 0.5 * s0
