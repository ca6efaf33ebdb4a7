"""Verification of the Lagrangian ISPH solver (fast tier: small particle sets).

Ladder (issue 5): operators on perturbed lattices (tests/test_sph_moving.py); a stratified
fluid at rest stays at rest with shifting on; the discrete energy balance; pure conduction;
the cavity at Ra = 1e3 against the references; failures are reported, never raised.
"""

import numpy as np
import pytest

from cavitybench.analysis import literature
from cavitybench.api.metrics import compute_metrics
from cavitybench.api.fields import TensorGridFields
from cavitybench.api.scene import Scene
from cavitybench.api.solver import Progress, Status
from cavitybench.harness.runner import Case, solve_case
from cavitybench_solvers.lagrangian_isph import LagrangianISPHSolver
from cavitybench_solvers.lagrangian_isph.march import ParticleMarch
from cavitybench_solvers.lagrangian_isph.scheme import LagrangianISPH, ParticleEscape, Settings


def solve(ra, n, options=None, **scene_kw):
    sol, _ = solve_case(Case("lagrangian-isph", Scene(ra=ra, **scene_kw), n, options))
    return sol




def _stratified_speed(steps=200, **settings):
    """Max speed after ``steps`` steps from rest with T = y on every wall and inside, Ra=1e6."""
    m = LagrangianISPH(20, 1e6, 0.71, settings=Settings(**settings),
                       wall_temperature=lambda x, y: y)
    for _ in range(steps):
        m.step(m.time_step()[0])
    return float(np.max(np.hypot(m.u, m.v))), m.t


def test_stratified_fluid_stays_at_rest_with_shifting():
    """Buoyant pressure mirror + kernel-gradient correction + shifting: hydrostatic balance.

    Bound: |u| < 1e-5 after 200 steps (t = 0.019, about 2.5 buoyancy periods) at Ra = 1e6,
    where the velocity scale is 0.35 sqrt(Ra Pr) = 295 (measured: 5e-8)."""
    speed, t = _stratified_speed(shifting=True)
    assert t > 0.018 and speed < 1e-5


@pytest.mark.parametrize("settings", [{"kernel_gradient_correction": False},
                                      {"pressure_mirror": "neumann"}])
def test_stratified_rest_fails_without_its_ingredients(settings):
    """The test above can fail: without the correction (or with a Neumann pressure copy,
    which drops the buoyancy at the horizontal walls) spurious currents appear."""
    try:
        speed, _ = _stratified_speed(steps=100, **settings)
    except ParticleEscape:  # particles pushed through a wall: the strongest form of failure
        return
    assert speed > 1e-2


def test_discrete_energy_balance_without_shifting():
    """sum V (T^{n+1} - T^n) = dt (F_hot - F_cold): the wall fluxes are the heat the
    Laplacian exchanges with the wall images, all interior exchanges cancel pairwise."""
    m = LagrangianISPH(16, 1e4, 0.71, settings=Settings(shifting=False))
    for _ in range(30):
        dt, _ = m.time_step()
        T0 = m.T.copy()
        f = m.step(dt)
        gain = m.volume * np.sum(m.T - T0)
        assert abs(gain - dt * (f["nu_hot"] - f["nu_cold"])) < 1e-12 * dt * f["nu_hot"] + 1e-15


@pytest.mark.parametrize("gamma", [0.0, 0.05])
def test_density_invariance_evens_out_a_disordered_lattice(gamma):
    """Particles displaced at random (up to 0.15 dx), at rest, no buoyancy, no shifting: the
    divergence-free PPE alone leaves them where they are (u stays 0), the density-invariance
    term moves them towards uniform density (measured: kernel-sum spread 0.045 -> 0.009 in
    100 steps at gamma = 0.05, -> 0.025 at 0.01)."""
    m = LagrangianISPH(16, 0.0, 0.71, settings=Settings(density_invariance=gamma,
                                                        shifting=False))
    m.pos += np.random.default_rng(0).uniform(-0.15, 0.15, m.pos.shape) * m.dx
    spread0 = np.std(m.number_density(m.stencil(timed=False)) / m.C0)
    for _ in range(100):
        m.step(m.time_step()[0])
    spread = np.std(m.number_density(m.stencil(timed=False)) / m.C0)
    if gamma == 0:
        assert np.max(np.abs(m.u)) == 0.0 and spread == pytest.approx(spread0, rel=1e-12)
    else:
        assert spread < 0.5 * spread0


def test_flow_starts_from_rest_and_keeps_centro_symmetry():
    m = LagrangianISPH(16, 1e3, 0.71)
    for _ in range(100):
        m.step(m.time_step()[0])
    assert np.max(np.abs(m.v)) > 0.5
    # the cavity problem is symmetric under (x, y) -> (1 - x, 1 - y), T -> 1 - T, u -> -u,
    # and so are the initial lattice and the discrete scheme
    mirror = 1.0 - m.pos
    idx = np.lexsort((mirror[:, 1], mirror[:, 0]))
    own = np.lexsort((m.pos[:, 1], m.pos[:, 0]))
    assert np.allclose(m.pos[own], mirror[idx], atol=1e-9)
    assert np.allclose(m.u[own], -m.u[idx], atol=1e-7 * np.abs(m.u).max())


def test_cavity_ra_1e3_coarse():
    """Ra = 1e3 on 16^2 particles: Nu within 2 %, velocity maxima within 3 % (measured
    +0.5 %, -1.4 %, -1.5 %); hot and cold wall agree; disorder is recorded."""
    sol = solve(1e3, 16)
    assert sol.status == Status.CONVERGED, sol.run.reason
    m = compute_metrics(sol)
    for key, tol in (("nu_hot_mean", 0.02), ("u_max", 0.03), ("v_max", 0.03)):
        ref = literature.primary(1e3, key).value
        assert abs(m[key] / ref - 1) < tol, (key, m[key], ref)
    h = sol.history.to_dict()
    assert {"nn_spread", "nn_min", "volume_drift"} <= set(h)
    assert 0 < h["nn_spread"][-1] < 0.5 and abs(h["volume_drift"][-1]) < 0.05
    assert len(sol.run.extra["window_means_nu_hot"]) == 8  # two halves of four batches
    # the time average carries its uncertainty, and it is not vanishingly small
    assert 1e-5 < sol.uncertainty["nu_hot_mean"] < 0.01 * sol.nu_hot_mean


def test_cavity_ra_1e5_coarse():
    """Ra = 1e5, away from the Ra = 1e3 case the shifting defaults were tuned on: on 20^2
    the hot-wall Nu within 1 % of Hortmann (measured +0.29 % with u = 0.27 %), the velocity
    maxima within 7 % and 9 % of de Vahl Davis (measured -5.5 %, -7.4 %: 20^2 is coarse for
    the thin boundary layers), the cold wall within 1 % as well (measured -0.25 %)."""
    sol = solve(1e5, 20)
    assert sol.status == Status.CONVERGED, sol.run.reason
    m = compute_metrics(sol)
    for key, tol in (("nu_hot_mean", 0.01), ("nu_cold_mean", 0.01), ("u_max", 0.07),
                     ("v_max", 0.09)):
        # at steady state both walls carry the same heat: the cold wall against the hot's
        ref = literature.primary(1e5, key.replace("cold", "hot")).value
        assert abs(m[key] / ref - 1) < tol, (key, m[key], ref)


def test_repeats_sample_the_realisation_noise():
    """Issue 30: a repeat after the first starts from a seeded jitter of 1e-6 dx, so at
    Ra = 1e5 it ends on another realisation: its Nu differs from the first repeat's by far
    more than the jitter, and by no more than their batch-means uncertainties allow."""
    scene = Scene(ra=1e5)
    first, again = (solve_case(Case("lagrangian-isph", scene, 20, repeat=k))[0] for k in (0, 1))
    assert first.status == again.status == Status.CONVERGED
    a, b = compute_metrics(first), compute_metrics(again)
    for key in ("nu_hot_mean", "u_max", "v_max"):
        assert abs(a[key] / b[key] - 1) > 1e-5, key
        u = np.hypot(first.uncertainty[key], again.uncertainty[key])
        assert abs(a[key] - b[key]) <= 3 * u, (key, a[key], b[key], u)


def test_a_started_march_begins_from_the_fields_it_is_given():
    """A companion's start (Progress.start): u, v and T at the particles are the given fields
    sampled there, bicubic and so exact for these polynomials, and no longer the seed's state
    of rest."""
    x = y = np.linspace(0.0, 1.0, 9)
    X, Y = np.meshgrid(x, y, indexing="ij")
    fields = TensorGridFields(x, y, {"u": X * Y**2, "v": X**3 - Y, "T": 1 - X + X * Y})
    march = ParticleMarch("lagrangian-isph", Scene(ra=1e6), 8,
                          LagrangianISPHSolver.resolve_options({}), Progress(start=fields))
    px, py = march.model.pos[:, 0], march.model.pos[:, 1]
    assert np.allclose(march.model.u, px * py**2, atol=1e-13)
    assert np.allclose(march.model.v, px**3 - py, atol=1e-13)
    assert np.allclose(march.model.T, 1 - px + px * py, atol=1e-13)


def test_companions_start_from_the_run_where_the_flow_disorders_them_in_time():
    """The started companion's criterion (windows of 0.0125, steady from t = 0.1) where the
    a-priori velocity crosses the cavity 20 times within it (Ra Pr >= 3.3e5): at Ra = 1e6,
    Pr = 0.71, not at 1e5, and not at 1e6 for Pr = 0.01."""
    start = LagrangianISPHSolver.companion_start
    assert start(Scene(ra=1e6)) == {"steady_window": 0.0125}
    assert start(Scene(ra=3.3e5, pr=1.0)) == {"steady_window": 0.0125}
    assert start(Scene(ra=3.2e5, pr=1.0)) is None
    assert start(Scene(ra=1e5)) is None and start(Scene(ra=1e6, pr=0.01)) is None


def test_transient_history_follows_an_independent_solver():
    """The Nu_hot(t) history of a transient run from rest against finite differences at
    41^2 (a different discretisation of the same equations): within 1 % of it at every
    sample after the first (measured max 0.19 % on 12^2); the kinetic energy within 25 %
    (measured 13-17 %: 12^2 particles under-resolve the starting boundary layers)."""
    scene = dict(mode="transient", t_end=0.05, history_interval=0.01)
    sol = solve(1e3, 12, **scene)
    assert sol.status == Status.CONVERGED
    h = sol.history.to_dict()
    assert np.isclose(h["t"][-1], 0.05) and len(h["t"]) >= 6
    ref, _ = solve_case(Case("fd", Scene(ra=1e3, **scene), 41))
    g = ref.history.to_dict()
    for key, tol in (("nu_hot", 0.01), ("kinetic_energy", 0.25)):
        other = np.interp(h["t"][1:], g["t"], g[key])
        assert np.max(np.abs(h[key][1:] / other - 1)) < tol, key


def test_unstable_time_step_is_a_reported_failure():
    sol = solve(1e5, 12, {"dt_safety": 20.0})
    assert sol.status == Status.DIVERGED
    assert "step" in sol.run.reason


def _taylor_green_rate(n, nu=0.1, t_end=0.1):
    """Kinetic-energy decay rate of the Taylor-Green vortex in a periodic box (exact:
    16 pi^2 nu for u = (-cos 2pi x sin 2pi y, sin 2pi x cos 2pi y) e^{-8 pi^2 nu t})."""
    m = LagrangianISPH(n, 0.0, nu, periodic=True)
    x, y = m.pos[:, 0], m.pos[:, 1]
    m.u = -np.cos(2 * np.pi * x) * np.sin(2 * np.pi * y)
    m.v = np.sin(2 * np.pi * x) * np.cos(2 * np.pi * y)
    t, E = [], []
    while m.t < t_end:
        m.step(m.time_step()[0])
        t.append(m.t)
        E.append(np.sum(m.u**2 + m.v**2))
    rate = -np.polyfit(t, np.log(E), 1)[0]
    return rate / (16 * np.pi**2 * nu) - 1


def test_taylor_green_decay_rate():
    """Measured: -2.4 % at 20^2, -0.75 % at 40^2 (Re = 10, t = 0.1, shifting on)."""
    e20, e40 = _taylor_green_rate(20), _taylor_green_rate(40)
    assert abs(e20) < 0.035 and abs(e40) < 0.012
    assert abs(e40) < 0.5 * abs(e20)  # converges


@pytest.mark.slow
def test_lid_driven_cavity_re100_against_ghia():
    """Re = U L / nu = 100 (nu = Pr = 1, U_lid = 100 in units of alpha/L) on 32^2 particles
    to t = 0.2 (20 lid passes): u / U on x = 0.5 against Ghia et al. (1982) Table I.
    Measured: max error 0.016 (of U), 120 wall reflections near the lid corners."""
    import csv
    from importlib.resources import files

    text = files("cavitybench_reference_data").joinpath("ghia1982_lid_re100.csv").read_text()
    rows = list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
    y = np.array([float(r["y"]) for r in rows])
    u_ref = np.array([float(r["u"]) for r in rows])
    m = LagrangianISPH(32, 0.0, 1.0, lid_velocity=100.0)
    while m.t < 0.2:
        m.step(m.time_step()[0])
    u = m.sample(np.column_stack([np.full(y.size, 0.5), y]))["u"][0] / 100.0
    assert np.max(np.abs(u - u_ref)) < 0.03
