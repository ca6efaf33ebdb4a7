"""Linear stability of the spectral steady states: the spectrum at Ra = 0 (known exactly),
shift-invert Arnoldi against a dense QZ solve of the same pencil, both symmetry classes, and
the onset search on the conducting-wall cavity (Winters 1987)."""

import json
import math

import numpy as np
import pytest

from cavitybench.cli import main
from cavitybench.solver import Progress
from cavitybench_solvers.spectral import SpectralSolver
from cavitybench_solvers.spectral.discretisation import StreamfunctionTemperature
from cavitybench_solvers.spectral.stability import dense_spectrum, leading_eigenvalues
from cavitybench_solvers.spectral.steady import steady_state
from cavitybench.scene import Scene

#: The slowest Stokes mode of the clamped unit square, lambda = -52.3447 Pr (alpha / L^2);
#: issue 13 gives the value.
STOKES = 52.3447


def _heat_modes(walls):
    """-pi^2 (m^2 + n^2): sin(m pi x) cos(n pi y), n >= 0 (adiabatic), or sin sin (n >= 1)."""
    n0 = 0 if walls == "adiabatic" else 1
    return sorted(-math.pi**2 * (m * m + n * n) for m in range(1, 6) for n in range(n0, 6))


@pytest.mark.parametrize("walls", ["adiabatic", "conducting"])
def test_conduction_spectrum_is_the_heat_modes_and_the_stokes_modes(walls):
    model = StreamfunctionTemperature(20, 20, 0.71, 1.0, walls)
    z = model.conduction_state()
    found = np.sort(np.concatenate([dense_spectrum(model, z, 0.0, p) for p in (1, -1)]).real)
    found = found[::-1]
    heat = _heat_modes(walls)[::-1][:4]
    for lam in heat:  # each heat mode is an eigenvalue, to round-off
        assert np.min(np.abs(found - lam)) < 1e-8 * abs(lam), lam
    # the rest of the rightmost eigenvalues are Stokes modes, the slowest at -52.3447 Pr
    stokes = [lam for lam in found[:8] if np.min(np.abs(np.array(_heat_modes(walls)) - lam))
              > 1e-6 * abs(lam)]
    assert abs(stokes[0] / (-STOKES * 0.71) - 1) < 2e-6, stokes[0]
    # the shift-invert search finds the same rightmost eigenvalue
    ev = leading_eigenvalues(model, z, 0.0)
    assert abs(ev["leading"][0] - found[0]) < 1e-9 * abs(found[0])


def test_shift_invert_agrees_with_dense_qz_on_both_symmetry_classes():
    scene = Scene(ra=1e5)
    model, z, _ = steady_state(SpectralSolver, scene, 16, SpectralSolver.resolve_options({}),
                               Progress())
    ev = leading_eigenvalues(model, z, 1e5)
    for name, parity in (("symmetric", 1), ("antisymmetric", -1)):
        qz = dense_spectrum(model, z, 1e5, parity)
        qz = qz[qz.imag >= -1e-9]
        for re, im in ev[name][:3]:
            assert np.min(np.abs(qz - complex(re, im))) < 1e-7 * abs(complex(re, im)), \
                (name, re, im)
        assert abs(ev[name][0][0] - qz[0].real) < 1e-7 * abs(qz[0])  # none missed on the right


def test_the_full_system_has_the_union_of_both_classes():
    """The reduction is exact for the eigenproblem too: the full Jacobian's spectrum is the
    union of the two classes'."""
    half = StreamfunctionTemperature(10, 10, 0.71, 1.0, "adiabatic")
    full = StreamfunctionTemperature(10, 10, 0.71, 1.0, "adiabatic", reduced=False)
    model, z, _ = steady_state(SpectralSolver, Scene(ra=3e4), 10,
                               SpectralSolver.resolve_options({}), Progress())
    zf = np.concatenate([half.sym.expand(z[:half.sym.n_even], 1),
                         half.sym.expand(z[half.sym.n_even:], -1)])
    both = np.concatenate([dense_spectrum(half, z, 3e4, p) for p in (1, -1)])
    whole = dense_spectrum(full, zf, 3e4)
    assert both.size == whole.size
    for lam in both[np.argsort(-both.real)][:20]:
        assert np.min(np.abs(whole - lam)) < 1e-7 * abs(lam), lam
    for lam in whole[np.argsort(-whole.real)][:20]:
        assert np.min(np.abs(both - lam)) < 1e-7 * abs(lam), lam


def test_onset_with_conducting_walls_is_winters(tmp_path, monkeypatch, capsys):
    """Winters (1987): Ra_c = 2.1e6 (two digits, CHECKED). At degrees 24 and 32 the search is
    within 1 % of it and the two degrees agree to 0.5 %; --json prints the fields."""
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    main(["onset", "--walls", "conducting", "--resolutions", "24,32", "--ra-start", "1e6",
          "--rtol", "1e-3", "--json"])
    text = capsys.readouterr().out
    out = json.loads(text[text.index("{"):])
    assert abs(out["ra_c"] / 2.1e6 - 1) < 0.01, out
    assert out["ra_c_uncertainty"] < 0.005 * out["ra_c"], out
    assert 1000 < out["omega_c"] < 3000 and out["omega_c_uncertainty"] is not None
    assert (tmp_path / "results" / "reports" / "onset-spectral-conducting.md").exists()


# ---------------------------------------------------------------------- FEM against spectral
def test_fem_conduction_spectrum_converges_to_the_exact_one():
    """FEM at Ra = 0: the slowest heat mode -pi^2 and the slowest Stokes mode -52.3447 Pr;
    the errors fall by more than 8 from 8 to 16 elements (P2 eigenvalues converge as h^4)."""
    from cavitybench.runner import Case, solve_case

    heat, stokes = [], []
    for n in (8, 16):
        sol = solve_case(Case("fem", Scene(ra=0.0, outputs=("metrics", "eigenvalues")), n))[0]
        found = [complex(*c) for c in sol.run.extra["eigenvalues"]["full"]]
        heat.append(abs(found[0].real / -math.pi**2 - 1))
        mode = min(found, key=lambda c: abs(c.real + STOKES * 0.71))
        stokes.append(abs(mode.real / (-STOKES * 0.71) - 1))
    # measured: heat 5.3e-5 -> 3.5e-6, Stokes 3.5e-3 -> 2.7e-4
    assert heat[1] < heat[0] / 8 and heat[1] < 1e-5, heat
    assert stokes[1] < stokes[0] / 8 and stokes[1] < 5e-4, stokes


def test_fem_and_spectral_agree_on_the_leading_pair_at_ra_1e6():
    """The issue's check: three digits in the leading complex pair (-67 +- 565i); measured at
    FEM 24 and spectral 40."""
    from cavitybench.runner import Case, solve_case

    scene = Scene(ra=1e6, outputs=("metrics", "eigenvalues"))
    pairs = {}
    for solver, n in (("fem", 24), ("spectral", 40)):
        sol = solve_case(Case(solver, scene, n))[0]
        pairs[solver] = complex(*sol.run.extra["eigenvalues"]["leading_pair"])
    assert abs(pairs["fem"] - pairs["spectral"]) < 1e-3 * abs(pairs["spectral"]), pairs
    assert abs(pairs["spectral"] - complex(-67, 565)) < 1.0
