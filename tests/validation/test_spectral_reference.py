"""The spectral solver as the reference at Ra = 1e6 ... 1e8 (slow tier: about 4 minutes).

Targets (issue 13): every Le Quere (1991) value to its printed digits at the default degree,
or the deviation named and shown converged; self-convergence between the default degree and
16 more: Nu to 1e-7 relative at Ra <= 1e6, at 1e8 Nu to 1e-6 and the velocity maxima to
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

from cavitybench import reference
from cavitybench.metrics import compute_metrics
from cavitybench.runner import Case, solve_case
from cavitybench.scene import load_scene
from cavitybench_solvers.spectral import SpectralSolver

pytestmark = pytest.mark.slow

#: (Ra, metric) -> why the printed digits are not met (the deviation, shown converged below).
DEVIATIONS = {(1e7, "u_max"): 4e-5, (1e7, "v_max"): 2.5e-4}


def _run(preset, n=None):
    scene = load_scene(preset)
    sol = solve_case(Case("spectral", scene, n))[0]
    assert sol.status.value == "converged", sol.run.reason
    return compute_metrics(sol, scene.aspect), sol


@pytest.fixture(scope="module")
def pairs():
    """(default-degree metrics, metrics at the default + 16) per preset."""
    out = {}
    for preset in ("dvd-1e6", "lequere-1e7", "lequere-1e8"):
        scene = load_scene(preset)
        n = SpectralSolver.resolution_for(scene)
        out[preset] = (_run(preset)[0], _run(preset, n + 16)[0])
    return out


@pytest.mark.parametrize("preset", ["dvd-1e6", "lequere-1e7", "lequere-1e8"])
def test_le_quere_to_the_printed_digits(pairs, preset):
    m, finer = pairs[preset]
    ra = load_scene(preset).ra
    for q in ("nu_hot_mean", "nu_max", "nu_min", "u_max", "v_max"):
        ref = reference.get("LeQuere1991_spectral", ra, q)
        if (ra, q) in DEVIATIONS:
            assert abs(m[q] / ref.value - 1) <= DEVIATIONS[(ra, q)], (q, m[q], ref.text)
            assert abs(finer[q] / m[q] - 1) <= 1e-6, (q, m[q], finer[q])  # converged
            continue
        assert abs(m[q] - ref.value) <= ref.uncertainty * (1 + 1e-9), (q, m[q], ref.text)


@pytest.mark.parametrize("preset,nu_tol,vel_tol", [("dvd-1e6", 1e-7, 1e-6),
                                                   ("lequere-1e7", 1e-7, 1e-5),
                                                   ("lequere-1e8", 1e-6, 1e-4)])
def test_self_convergence_between_the_default_and_a_finer_degree(pairs, preset, nu_tol,
                                                                 vel_tol):
    m, finer = pairs[preset]
    for q in ("nu_hot_mean", "nu_bar"):
        assert abs(m[q] / finer[q] - 1) <= nu_tol, (q, m[q], finer[q])
    for q in ("u_max", "v_max", "nu_max"):
        assert abs(m[q] / finer[q] - 1) <= vel_tol, (q, m[q], finer[q])
