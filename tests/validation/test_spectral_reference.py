"""The spectral solver as the reference at Ra = 1e6 ... 1e8 (slow tier: about 10 minutes).

Targets (issue 13): every Le Quere (1991) value to its printed digits at the default degree,
or the deviation named and shown converged; self-convergence between the two finest degrees of
a ladder: Nu to 1e-7 relative at Ra <= 1e6, at 1e8 Nu to 1e-6 and the velocity maxima to
1e-4.

Two printed values are not met, and both deviations are converged to far more digits than
they amount to (measured here; see the closing note of issue 13):

- Ra = 1e7, u_max: 148.5855 against the printed 148.58 (3.7e-5 relative; 148.58558 at
  N = 80, 148.58551 at 96);
- Ra = 1e7, v_max: 699.330 against 699.18 (2.1e-4; 699.32993 at 80, 699.33024 at 96). The
  other public quotation of Le Quere's value (Demou 2018's free-fall 0.2211, i.e. 699.2 to its
  four digits) agrees with ours, 0.221147 in free-fall units.
"""

import pytest

from cavitybench.analysis import literature
from cavitybench.api.metrics import compute_metrics
from cavitybench.api.scene import load_scene
from cavitybench.harness.runner import Case, solve_case
from cavitybench_solvers.spectral import SpectralSolver

pytestmark = pytest.mark.slow

#: (Ra, metric) -> why the printed digits are not met (the deviation, shown converged below).
DEVIATIONS = {(1e7, "u_max"): 4e-5, (1e7, "v_max"): 2.5e-4}


#: The two finest degrees of each self-convergence ladder (one of them the default).
LADDERS = {"dvd-1e6": (64, 80), "lequere-1e7": (80, 96), "lequere-1e8": (112, 128)}


def _run(preset, n):
    scene = load_scene(preset)
    sol = solve_case(Case("spectral", scene, n))[0]
    assert sol.status.value == "converged", sol.run.reason
    return compute_metrics(sol, scene.aspect)


@pytest.fixture(scope="module")
def pairs():
    """{preset: {degree: metrics}} on the two finest degrees of its ladder."""
    return {preset: {n: _run(preset, n) for n in ladder} for preset, ladder in LADDERS.items()}


@pytest.mark.parametrize("preset", list(LADDERS))
def test_le_quere_to_the_printed_digits_at_the_default_degree(pairs, preset):
    scene = load_scene(preset)
    n = SpectralSolver.resolution_for(scene)
    assert n in LADDERS[preset]
    m, other = pairs[preset][n], pairs[preset][next(k for k in LADDERS[preset] if k != n)]
    for q in ("nu_hot_mean", "nu_max", "nu_min", "u_max", "v_max"):
        ref = literature.get("LeQuere1991_spectral", scene.ra, q)
        if (scene.ra, q) in DEVIATIONS:
            assert abs(m[q] / ref.value - 1) <= DEVIATIONS[(scene.ra, q)], (q, m[q], ref.text)
            assert abs(other[q] / m[q] - 1) <= 1e-6, (q, m[q], other[q])  # converged
            continue
        assert abs(m[q] - ref.value) <= ref.uncertainty * (1 + 1e-9), (q, m[q], ref.text)


@pytest.mark.parametrize("preset,nu_tol,vel_tol", [("dvd-1e6", 1e-7, 1e-6),
                                                   ("lequere-1e7", 1e-7, 1e-5),
                                                   ("lequere-1e8", 1e-6, 1e-4)])
def test_self_convergence_between_the_two_finest_degrees(pairs, preset, nu_tol, vel_tol):
    coarse, fine = (pairs[preset][n] for n in LADDERS[preset])
    for q in ("nu_hot_mean", "nu_bar"):
        assert abs(coarse[q] / fine[q] - 1) <= nu_tol, (q, coarse[q], fine[q])
    for q in ("u_max", "v_max", "nu_max"):
        assert abs(coarse[q] / fine[q] - 1) <= vel_tol, (q, coarse[q], fine[q])
