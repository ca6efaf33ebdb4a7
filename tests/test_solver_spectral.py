"""The spectral solver, verified in steps: collocation pieces on polynomials (exact), the
centro-symmetric reduction, the Jacobian against finite differences of the residual,
conduction, exponential self-convergence, then the cavity against Hortmann et al. (1990) and
Le Quere (1991) at Ra = 1e4 ... 1e6 (1e7 and 1e8 in tests/validation)."""

import math

import numpy as np
import pytest

from cavitybench.analysis import literature
from cavitybench.api.metrics import compute_metrics
from cavitybench.api.scene import Scene, load_scene
from cavitybench.harness.runner import Case, solve_case
from cavitybench_solvers.spectral import SpectralSolver
from cavitybench_solvers.spectral import chebyshev as cheb
from cavitybench_solvers.spectral.discretisation import StreamfunctionTemperature, Symmetry


# ---------------------------------------------------------------------- collocation pieces
@pytest.mark.parametrize("n", [6, 17, 48])
def test_derivative_matrices_are_exact_on_polynomials_of_degree_n(n):
    x = cheb.nodes(n)
    rng = np.random.default_rng(n)
    c = rng.standard_normal(n + 1)
    p = np.polynomial.Polynomial(c)
    D = cheb.derivative_matrices(n, 4)
    for k in range(4):
        exact = p.deriv(k + 1)(x)
        assert np.max(np.abs(D[k] @ p(x) - exact)) <= 1e-10 * n ** (2 * k + 2) * max(
            1.0, np.max(np.abs(exact))), k


@pytest.mark.parametrize("n", [8, 21, 40])
def test_clamped_matrices_differentiate_clamped_polynomials_exactly(n):
    """v = (1 - x^2)^2 r(x), deg r <= n - 2, is in the clamped space; its k-th derivative at
    every node from its interior values."""
    x = cheb.nodes(n)
    r = np.polynomial.Polynomial(np.random.default_rng(1).standard_normal(n - 1))
    v = np.polynomial.Polynomial([1, 0, -1]) ** 2 * r
    C = cheb.clamped_matrices(n, 4)
    for k in range(5):
        exact = v.deriv(k)(x)
        err = np.max(np.abs(C[k] @ v(x[1:-1]) - exact))
        assert err <= 1e-10 * n ** (2 * k + 2) * max(1.0, np.max(np.abs(exact))), k
    assert np.all(C[0][[0, -1]] == 0) and np.allclose(C[1][[0, -1]], 0, atol=1e-9 * n**2)


def test_nodes_are_symmetric_and_increasing():
    x = cheb.nodes(31)
    assert np.all(np.diff(x) > 0) and np.array_equal(x, -x[::-1])


@pytest.mark.parametrize("n", [4, 9, 32])
def test_clenshaw_curtis_is_exact_for_degree_n_and_interpolation_reproduces(n):
    x = cheb.nodes(n)
    w = cheb.clenshaw_curtis_weights(n)
    for k in range(n + 1):
        exact = (1 - (-1) ** (k + 1)) / (k + 1)
        assert abs(w @ x**k - exact) < 1e-13, k
    p = np.polynomial.Polynomial(np.random.default_rng(2).standard_normal(n + 1))
    s = np.linspace(-1, 1, 37)
    assert np.allclose(cheb.interpolation_matrix(n, s) @ p(x), p(s), atol=1e-11)
    assert np.array_equal(cheb.interpolation_matrix(n, x[2:3]), np.eye(n + 1)[2:3])


# ---------------------------------------------------------------------- the discrete problem
@pytest.mark.parametrize("M", [12, 15])
def test_symmetry_fold_is_the_operator_on_the_expansion(M):
    rng = np.random.default_rng(M)
    A = rng.standard_normal((5, M))
    sym = Symmetry(M)
    for parity, n in ((+1, sym.n_even), (-1, sym.n_odd)):
        h = rng.standard_normal(n)
        full = sym.expand(h, parity)
        assert np.allclose(full[::-1], parity * full)
        assert np.allclose(sym.fold(A, parity) @ h, A @ full)
        import scipy.sparse as sp
        assert np.allclose(sym.fold(sp.csr_matrix(A), parity) @ h, A @ full)


@pytest.mark.parametrize("reduced", [True, False])
@pytest.mark.parametrize("walls,aspect", [("adiabatic", 1.0), ("conducting", 0.7)])
def test_jacobian_matches_finite_differences_of_the_residual(reduced, walls, aspect):
    m = StreamfunctionTemperature(9, 8, 0.9, aspect, walls, reduced=reduced)
    rng = np.random.default_rng(3)
    z = rng.standard_normal(m.n_unknowns) * 0.3
    ra = 3e3
    J = m.jacobian(z, ra)
    dz = rng.standard_normal(m.n_unknowns)
    eps = 1e-6
    fd = (m.residual(z + eps * dz, ra) - m.residual(z - eps * dz, ra)) / (2 * eps)
    assert np.max(np.abs(J @ dz - fd)) <= 1e-7 * np.max(np.abs(fd))


def test_symmetric_states_have_a_symmetric_residual():
    """The reduction is exact: at a symmetric state the full residual is even in psi and odd
    in T, so dropping the mirror rows loses nothing."""
    full = StreamfunctionTemperature(10, 12, 0.71, 1.2, "adiabatic", reduced=False)
    half = StreamfunctionTemperature(10, 12, 0.71, 1.2, "adiabatic")
    z = np.random.default_rng(4).standard_normal(half.n_unknowns)
    zf = np.concatenate([half.sym.expand(z[:half.sym.n_even], 1),
                         half.sym.expand(z[half.sym.n_even:], -1)])
    R = full.residual(zf, 2e4)
    r_psi, r_T = R[:full.M], R[full.M:]
    assert np.allclose(r_psi[::-1], r_psi, atol=1e-9 * np.abs(r_psi).max())
    assert np.allclose(r_T[::-1], -r_T, atol=1e-9 * np.abs(r_T).max())
    assert np.allclose(half.residual(z, 2e4), np.concatenate([r_psi[:half.sym.n_even],
                                                              r_T[:half.sym.n_odd]]))


def test_grid_sequencing_interpolation_is_exact_for_the_coarse_polynomials():
    coarse = StreamfunctionTemperature(10, 10, 0.71, 1.0, "adiabatic")
    fine = StreamfunctionTemperature(16, 16, 0.71, 1.0, "adiabatic")
    z = np.random.default_rng(5).standard_normal(coarse.n_unknowns)
    back = coarse.interpolate_from(fine, fine.interpolate_from(coarse, z))
    assert np.allclose(back, z, atol=1e-10)


# ---------------------------------------------------------------------- solutions
def _metrics(scene, n, **options):
    sol = solve_case(Case("spectral", scene, n, options))[0]
    assert sol.status.value == "converged", sol.run.reason
    return compute_metrics(sol, scene.aspect), sol


@pytest.mark.parametrize("walls,aspect", [("adiabatic", 1.0), ("conducting", 1.0),
                                          ("adiabatic", 2.0)])
def test_conduction_gives_nu_one_to_round_off(walls, aspect):
    m, _ = _metrics(Scene(ra=0.0, horizontal_walls=walls, aspect=aspect), 12)
    for q in ("nu_hot_mean", "nu_cold_mean", "nu_bar"):
        assert abs(m[q] - 1.0) < 1e-12, q
    assert abs(m["u_max"]) < 1e-12


def test_the_full_system_agrees_with_the_symmetric_half():
    scene = load_scene("dvd-1e5")
    half, _ = _metrics(scene, 24)
    full, sol = _metrics(scene, 24, symmetry_reduction=False)
    assert sol.run.extra["newton_unknowns"] == 2 * 23 * 23
    for q in ("nu_hot_mean", "nu_max", "u_max", "v_max", "psi_max"):
        assert abs(full[q] / half[q] - 1) < 1e-10, q


def test_self_convergence_is_exponential():
    """At Ra = 1e4 the error against N = 40 falls by a factor of at least 8 per 4 degrees at
    every step from N = 12 to 28 (measured: 14 to 29). An algebraic order p would gain
    ((N + 4) / N)^p, which at 24 -> 28 is below 8 for any p < 13.5: the decay is exponential."""
    scene = load_scene("dvd-1e4")
    best = _metrics(scene, 40)[0]["nu_hot_mean"]
    errs = [abs(_metrics(scene, n)[0]["nu_hot_mean"] / best - 1) for n in (12, 16, 20, 24, 28)]
    assert all(b < a / 8 for a, b in zip(errs, errs[1:])), errs
    assert errs[-1] < 1e-7, errs


def _printed_agreement(value, ref):
    """Whether ``value`` rounds to the printed reference (within half its last digit)."""
    return abs(value - ref.value) <= ref.uncertainty * (1 + 1e-9)


@pytest.mark.parametrize("preset", ["dvd-1e4", "dvd-1e5", "dvd-1e6"])
def test_default_resolution_meets_the_printed_references(preset):
    """Hortmann et al. (1990) Nu at Ra = 1e4 ... 1e6 and every Le Quere (1991) value at 1e6,
    to the printed digits, at the degree chosen from the scene."""
    scene = load_scene(preset)
    m, sol = _metrics(scene, None)
    assert sol.resolution == SpectralSolver.resolution_for(scene)
    checked = 0
    for source in ("Hortmann1990_FV_extrapolated", "LeQuere1991_spectral"):
        for q in ("nu_hot_mean", "nu_max", "nu_min", "u_max", "v_max"):
            ref = literature.get(source, scene.ra, q)
            if ref is None:
                continue
            assert _printed_agreement(m[q], ref), (source, q, m[q], ref.text)
            for coord, at in ref.location.items():
                text = f"{at}"
                loc = m[f"{q}_{coord}"]
                assert abs(loc - at) <= 0.5 * literature.last_digit_unit(text) + 1e-12 or \
                    math.isclose(loc, at), (source, q, coord, loc, at)
            checked += 1
    assert checked >= 1


def test_resolution_is_chosen_from_the_scene():
    low, high = load_scene("dvd-1e3"), load_scene("lequere-1e8")
    assert SpectralSolver.resolution_for(low) < SpectralSolver.resolution_for(high)
    assert SpectralSolver.resolution_for(high) == 128
    assert SpectralSolver.resolution_for(low.with_(pr=0.071)) == \
        SpectralSolver.resolution_for(low.with_(ra=1e4))
    assert SpectralSolver.degree_y(40, 0.5) == 20 and SpectralSolver.degree_y(40, 2.0) == 80


@pytest.mark.parametrize("preset,n", [("dvd-1e4", 32), ("dvd-1e5", 48)])
def test_velocity_maxima_are_the_polynomials_to_round_off(preset, n):
    """Issue 30: u_max and v_max are the maxima of the discrete solution's own polynomial on
    the mid-lines, to round-off. Checked against an independent search: the roots of the
    derivative of the line's Chebyshev series (numpy.polynomial), fitted through its
    Gauss-Lobatto values. Measured: 1e-16 to 4e-15 relative."""
    from numpy.polynomial import chebyshev as C

    m, sol = _metrics(load_scene(preset), n)
    for metric, (name, axis) in {"u_max": ("u", "y"), "v_max": ("v", "x")}.items():
        s, f = sol.fields.line(name, axis, 0.5)
        t = 2 * (s - s[0]) / (s[-1] - s[0]) - 1
        series = C.Chebyshev.fit(t, f, len(s) - 1, domain=[-1, 1])
        roots = series.deriv().roots()
        roots = roots[np.isreal(roots)].real
        best = series(roots[(roots > -1) & (roots < 1)]).max()
        assert abs(m[metric] / best - 1) < 5e-14, (metric, m[metric], best)
