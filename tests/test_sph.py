"""Shared SPH numerics: kernel, mirror particles, operators on polynomials (81 x 81 grid)."""

import numpy as np
import pytest

from cavitybench.numerics.sph import Box, ParticleOperators, QuinticSpline, make_ghosts
from cavitybench.numerics.sph.ghosts import BOTTOM, LEFT, RIGHT, TOP

N = 81
DX = 1.0 / (N - 1)


def lattice(n=N):
    x = np.linspace(0, 1, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel()])


@pytest.fixture(scope="module", params=[1.0, 1.2, 1.5])
def setup(request):
    pos = lattice()
    k = QuinticSpline(request.param * DX)
    g = make_ghosts(pos, Box(), k.support)
    plain = ParticleOperators(pos, np.full(len(pos), DX * DX), k, g)
    corrected = ParticleOperators(pos, np.full(len(pos), DX * DX), k, g,
                                  kernel_gradient_correction=True)
    return request.param, pos, k, g, plain, corrected


def test_kernel_is_normalised_in_2d():
    k = QuinticSpline(0.37)
    # r W(r) is a polynomial of degree 6 on each of [0,h], [h,2h], [2h,3h]: Gauss-Legendre
    # with 8 points per piece integrates it exactly
    xg, wg = np.polynomial.legendre.leggauss(8)
    total = 0.0
    for a in (0.0, k.h, 2 * k.h):
        r = a + (xg + 1) * k.h / 2
        total += k.h / 2 * np.sum(wg * 2 * np.pi * r * k.value(r))
    assert total == pytest.approx(1.0, abs=1e-12)
    # the seed's printed constant 3/(478 pi) would give 3/7 of that: a silent Ra -> Ra/c
    assert 3 / (478 * np.pi) / k.sigma == pytest.approx(3 / 7)


def test_lattice_kernel_sum_is_one(setup):
    _, pos, k, g, plain, _ = setup
    s = plain.kernel_sum()
    assert np.max(np.abs(s - 1)) < 2e-4  # every particle, wall and corner ones included


def test_ghosts_complete_the_lattice(setup):
    _, pos, k, g, _, _ = setup
    # every lattice point within the support outside the box is present exactly once
    ext = int(np.ceil(k.support / DX))
    i = np.arange(-ext, N + ext)
    X, Y = np.meshgrid(i * DX, i * DX, indexing="ij")
    want = np.column_stack([X.ravel(), Y.ravel()])
    outside = (want[:, 0] < -1e-12) | (want[:, 0] > 1 + 1e-12) | (want[:, 1] < -1e-12) | \
        (want[:, 1] > 1 + 1e-12)
    dist = np.maximum(np.maximum(-want[:, 0], want[:, 0] - 1), np.maximum(-want[:, 1],
                                                                         want[:, 1] - 1))
    want = want[outside & (dist < k.support - 1e-12)]
    got = {tuple(np.round(p / DX).astype(int)) for p in g.positions}
    assert len(got) == g.size
    assert {tuple(np.round(p / DX).astype(int)) for p in want} == got


def test_gradient_of_linear_field(setup):
    """Lattice symmetry: no cross term; on-axis the factor L_11 (not 1) unless corrected."""
    h, pos, k, g, plain, corrected = setup
    tmap = g.temperature_map({LEFT: 1.0, RIGHT: 0.0, BOTTOM: None, TOP: None})
    T = 1 - pos[:, 0]
    for ops, bound in ((plain, 1e-3), (corrected, 1e-11)):
        Gx, bx, _ = ops.with_mirror(ops.Gx_raw, tmap)
        Gy, by, _ = ops.with_mirror(ops.Gy_raw, tmap)
        assert np.max(np.abs(Gy @ T + by)) < 1e-10
        err = np.max(np.abs(Gx @ T + bx + 1))
        assert err < bound
    # the plain gradient's factor is the same everywhere (the mirrors complete the lattice)
    Gx, bx, _ = plain.with_mirror(plain.Gx_raw, tmap)
    slope = -(Gx @ T + bx)
    assert np.ptp(slope) < 1e-12 and abs(slope[0] - 1) > 1e-5


def test_laplacian_of_quadratic_lattice_error(setup):
    """Interior lattice error of eq. (37) on x^2 + y^2: 1e-4 .. 1e-3 relative, not zero."""
    h, pos, k, g, plain, _ = setup
    f = pos[:, 0] ** 2 + pos[:, 1] ** 2
    inner = np.all((pos > k.support) & (pos < 1 - k.support), axis=1)
    rel = np.abs((plain.L_raw[:, :len(pos)] @ f)[inner] / 4 - 1)
    assert 1e-5 < rel.max() < 1e-3
    # with the velocity mirror (odd extension) the near-wall error of a field vanishing on the
    # walls stays of the same order: sin(pi x) sin(pi y)
    vel = g.velocity_map()
    L, _, _ = plain.with_mirror(plain.L_raw, vel)
    s = np.sin(np.pi * pos[:, 0]) * np.sin(np.pi * pos[:, 1])
    err = np.abs(L @ s + 2 * np.pi**2 * s)
    assert err.max() < 0.02 * 2 * np.pi**2


def test_laplacian_largest_eigenvalue_about_3_8_over_dx2():
    from scipy.sparse.linalg import eigs

    pos = lattice(41)
    dx = 1 / 40
    k = QuinticSpline(dx)
    g = make_ghosts(pos, Box(), k.support)
    ops = ParticleOperators(pos, np.full(len(pos), dx * dx), k, g)
    L, _, _ = ops.with_mirror(ops.L_raw, g.velocity_map())
    lam = abs(eigs(L, k=1, which="LM", v0=np.ones(len(pos)), return_eigenvectors=False)[0])
    assert 3.7 < lam * dx * dx < 3.9


def test_buoyant_pressure_rule():
    pos = lattice(11)
    k = QuinticSpline(0.1)
    g = make_ghosts(pos, Box(), k.support)
    pmap = g.pressure_map(buoyancy=100.0)
    p = np.arange(len(pos), dtype=float)
    T = pos[:, 1].copy()
    ghost_p = pmap.S @ p + pmap.S_T @ T + pmap.c
    src = g.source
    expect = p[src] + 100.0 * (T[src] - 0.5) * (g.positions[:, 1] - pos[src, 1])
    assert np.allclose(ghost_p, expect)
    # across the vertical walls the rule is a plain copy (no vertical offset)
    side = g.walls == LEFT
    assert np.allclose(ghost_p[side], p[src[side]])
    vmap = g.velocity_map()
    single = np.isin(g.walls, [LEFT, RIGHT, BOTTOM, TOP])
    assert np.allclose((vmap.S @ p)[single], -p[src[single]])
    assert np.allclose((vmap.S @ p)[~single], p[src[~single]])  # corners: two reflections


def test_kernel_laplacian_36_is_inconsistent_on_the_lattice():
    """Eq. (36) is an option for completeness: on the 81^2 lattice at h = dx it does not
    annihilate constants (|L 1| = 38, i.e. 6e-3 / dx^2) and its value on x^2 + y^2 ranges from
    -14 to 0.8 instead of 4: (37) is the one to use (grid ISPH with (36) gives Nu = 8.2 at
    Ra = 1e5, against 4.49 with (37))."""
    pos = lattice()
    k = QuinticSpline(DX)
    g = make_ghosts(pos, Box(), k.support)
    ops = ParticleOperators(pos, np.full(len(pos), DX * DX), k, g, laplacian="kernel")
    allpos = np.vstack([pos, g.positions])
    inner = np.all((pos > 0.1) & (pos < 0.9), axis=1)
    L1 = ops.L_raw @ np.ones(allpos.shape[0])
    assert np.abs(L1[inner]).max() * DX**2 > 1e-3
    f = allpos[:, 0] ** 2 + allpos[:, 1] ** 2
    lap = (ops.L_raw @ f)[inner] / 4
    assert lap.min() < 0 < lap.max() < 1
