"""Past the conducting onset (issue 33), slow tier: the Hopf consistency of the spectral limit
cycles and the transient solvers on the cycle, the claims of reports/hopf-spectral-conducting
and reports/cycle-conducting-ra2.15e6 run again (about 10 min with two workers).

    pytest tests/validation/test_past_the_onset.py -m slow
"""

import pytest

from cavitybench.harness.runner import Case, run_case
from cavitybench.harness.store import ResultStore
from cavitybench.studies.base import Runner, run_study
from cavitybench.studies.cycle import reference_values
from cavitybench.studies.hopf import HopfStudy, hopf_result
from cavitybench.studies.scenes import cycle_scene

pytestmark = pytest.mark.slow


def test_the_square_of_the_amplitude_meets_zero_at_the_onset(tmp_path):
    """Degree 32 at Ra = 2.12 ... 2.15e6 from the perturbed steady state: the A^2 line's
    intercept within 1 % of the runs' own eigenvalue onset and the frequency there within
    0.5 % of omega_c (issue 33's targets; measured -0.043 % and -0.031 %)."""
    record, _ = run_study(HopfStudy(), Runner(str(tmp_path), jobs=2))
    res = hopf_result(ResultStore(tmp_path).records(record.keys))
    assert res["kind"] == "supercritical"
    check = res["checks"][0]
    assert check["against"] == "the runs' own eigenvalues"
    assert check["ra_ok"] and check["omega_ok"], check


def test_fd_81_is_within_one_percent_in_frequency_of_the_spectral_cycle():
    """From rest: fd 81 settles on the cycle within 1 % of the spectral frequency (measured
    -0.84 %), fd 41 does not (-4.3 %): the frequency converges with the grid."""
    scene = cycle_scene(2.15e6)
    ref, _, _ = run_case(Case("spectral", scene, 40, {"cfl": 0.15}), estimate=None)
    omega = reference_values([ref])["cycle_frequency"][0]
    errors = {}
    for n in (41, 81):
        row, _, _ = run_case(Case("fd", scene, n), estimate=None)
        assert row["status"] == "converged", row["reason"]
        errors[n] = row["cycle_frequency"] / omega - 1
    assert abs(errors[81]) < 0.01 < abs(errors[41]), errors
