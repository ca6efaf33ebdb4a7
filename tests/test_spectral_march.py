"""The spectral time stepping (solvers/spectral/march.py, issue 33): its orders of accuracy in
time on a manufactured solution, the split of the right-hand side into its implicit and
explicit parts, the fast implicit solve against the dense LU, and the wall means it
records."""

import math

import numpy as np
import pytest

from cavitybench_solvers.spectral.discretisation import StreamfunctionTemperature
from cavitybench_solvers.spectral.fields import wall_nusselt
from cavitybench_solvers.spectral.implicit import FastImplicit
from cavitybench_solvers.spectral.march import SBDF, SpectralMarch, wall_means

RA = 1e4


def _model(walls="conducting", n=12, aspect=1.0):
    return StreamfunctionTemperature(n, n, 0.71, aspect, walls, reduced=False)


def _shapes(model):
    """Two smooth states: psi and theta as sine products at the interior nodes."""
    x, y = model.x[1:-1, None], model.y[None, 1:-1] / model.aspect
    s = np.sin(math.pi * x) * np.sin(math.pi * y)
    c = np.sin(2 * math.pi * x) * np.sin(math.pi * y) ** 2
    one = np.concatenate([(2.0 * s ** 2).ravel(), (0.3 * s).ravel()])
    two = np.concatenate([(1.0 * c * s).ravel(), (0.2 * c).ravel()])
    return one, two


@pytest.mark.parametrize("walls", ["conducting", "adiabatic"])
def test_the_split_is_the_residual(walls):
    """J0 z + E(z) = R(z), the discretisation's own residual, for any state."""
    model = _model(walls)
    march = SpectralMarch(model, RA, 1e-3)
    z = sum(_shapes(model)) + 0.01 * np.random.default_rng(1).standard_normal(2 * model.M)
    assert np.allclose(march.J0 @ z + march.explicit(z), model.residual(z, RA),
                       rtol=1e-10, atol=1e-9 * np.max(np.abs(model.residual(z, RA))))


def _exact(model):
    one, two = _shapes(model)

    def z(t):
        return math.sin(5 * t) * one + math.cos(3 * t) * two

    def dz(t):
        return 5 * math.cos(5 * t) * one - 3 * math.sin(3 * t) * two
    return z, dz


def _error(model, order, dt, t_end=0.4, implicit="fast"):
    z, dz = _exact(model)
    B = model.mass()

    def forcing(t):
        return B @ dz(t) - model.residual(z(t), RA)
    march = SpectralMarch(model, RA, dt, order, forcing=forcing, implicit=implicit)
    march.start(z(0.0), 0.0, history=[z(-k * dt) for k in range(1, order)])
    for _ in range(round(t_end / dt)):
        march.step()
    return float(np.max(np.abs(march.z - z(march.t)))) / float(np.max(np.abs(z(march.t))))


@pytest.mark.parametrize("implicit", ["fast", "lu"])
@pytest.mark.parametrize("order", [1, 2, 3])
def test_observed_order_in_time_on_a_manufactured_solution(order, implicit):
    """B dz/dt = R(z) + F(t) with F made for z_e(t) = sin(5t) z_1 + cos(3t) z_2 (no spatial
    error: the manufactured solution lives in the discrete space): the error at t = 0.4 falls
    as dt^order. SBDF3 reaches its order once dt is small against the stiff modes it
    damps: 2.63 and 2.75 from 0.01, 0.005, 0.0025; 2.95 and 2.98 from the steps here."""
    model = _model()
    dts = [0.02, 0.01, 0.005] if order < 3 else [0.00125, 0.000625, 0.0003125]
    errors = [_error(model, order, dt, implicit=implicit) for dt in dts]
    observed = [math.log2(errors[k] / errors[k + 1]) for k in range(2)]
    assert all(abs(p - order) < 0.15 for p in observed), (errors, observed)


@pytest.mark.parametrize("walls, n, aspect, ra", [
    ("conducting", 16, 1.0, 1e5), ("adiabatic", 24, 1.0, 2e8), ("adiabatic", 12, 2.0, 2.15e6),
    ("conducting", 20, 0.5, 1e7)])
@pytest.mark.parametrize("order", [1, 3])
def test_the_fast_implicit_solve_is_the_dense_lus(walls, n, aspect, ra, order):
    """(a_0 B - dt J0) z = r at the march's own time step, solved by fast diagonalisation
    with the rank-4 corrections and the Gauss-Seidel sweeps on the coupling, against the dense
    LU of the assembled matrix: equal to round-off, on square and tall or wide cavities (x
    and y degrees differ)."""
    from scipy.linalg import lu_factor, lu_solve

    ny = max(8, 2 * round(n * aspect / 2))
    model = StreamfunctionTemperature(n, ny, 0.71, aspect, walls, reduced=False)
    dt = 0.5 / ((0.25 * math.sqrt(ra) + 1.0) * max(n, ny))
    a0 = SBDF[order][0]
    A = a0 * model.mass().toarray() - dt * model.jacobian(model.conduction_state(), ra)
    rhs = np.random.default_rng(3).standard_normal(A.shape[0])
    exact = lu_solve(lu_factor(A), rhs)
    fast = FastImplicit(model, a0, dt, ra).solve(rhs)
    assert np.max(np.abs(fast - exact)) < 1e-12 * np.max(np.abs(exact))


def test_the_march_starts_from_its_state_alone():
    """Without a history the first steps take orders 1 and 2: still convergent, at most
    second order."""
    model = _model()
    z, dz = _exact(model)
    errors = []
    for dt in (0.01, 0.005):
        march = SpectralMarch(model, RA, dt, 3, forcing=lambda t, m=model: (
            m.mass() @ dz(t) - m.residual(z(t), RA)))
        march.start(z(0.0))
        for _ in range(round(0.4 / dt)):
            march.step()
        errors.append(float(np.max(np.abs(march.z - z(march.t)))))
    assert 1.8 < math.log2(errors[0] / errors[1]) < 3.2


@pytest.mark.parametrize("walls", ["conducting", "adiabatic"])
def test_wall_means_are_the_fields_wall_means(walls):
    model = _model(walls, aspect=2.0)
    z = sum(_shapes(model))
    hot, cold = wall_means(model)(z)
    wall = wall_nusselt(model, model.nodal_fields(z))
    assert hot == pytest.approx(wall["mean"]["hot"], rel=1e-12)
    assert cold == pytest.approx(wall["mean"]["cold"], rel=1e-12)


def test_the_march_refuses_the_reduced_system_and_unknown_orders():
    with pytest.raises(ValueError, match="full system"):
        SpectralMarch(StreamfunctionTemperature(8, 8, 0.71, 1.0, "adiabatic"), RA, 1e-3)
    with pytest.raises(ValueError, match="order"):
        SpectralMarch(_model(), RA, 1e-3, order=4)
    with pytest.raises(ValueError, match="implicit"):
        SpectralMarch(_model(), RA, 1e-3, implicit="cg")
