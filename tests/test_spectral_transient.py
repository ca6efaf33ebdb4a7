"""The spectral solver's transient mode (issue 33): from the seed's initial state it reaches
the steady state its own Newton solve finds, and its history converges in the time step at
the order of its start-up."""

import math

import pytest

from cavitybench.api.scene import Scene
from cavitybench.harness.runner import Case, run_case


def _transient(t_end, **options):
    scene = Scene(ra=1e4, mode="transient", t_end=t_end, history_interval=0.01,
                  outputs=("metrics", "history"))
    row, _, _ = run_case(Case("spectral", scene, 16, options), estimate=None)
    assert row["status"] == "converged", row["reason"]
    return row


def test_the_march_from_rest_reaches_the_newton_steady_state():
    steady, _, _ = run_case(Case("spectral", Scene(ra=1e4), 16), estimate=None)
    row = _transient(0.6)
    assert row["t_final"] == pytest.approx(0.6, rel=1e-12)
    # the slowest transient decays as exp(-t / 0.028) or so: at t = 0.6 it has gone
    for m in ("nu_hot_mean", "u_max", "v_max"):
        assert row[m] == pytest.approx(steady[m], rel=1e-8), m


def test_the_history_converges_at_second_order_in_the_time_step():
    """Nu(t = 0.05) at cfl 0.5, 0.25, 0.125: SBDF3 after an SBDF1 and an SBDF2 step, whose
    start-up error is second order (observed 1.83 and 2.04 from cfl 1, 0.5, 0.25, 0.125)."""
    nu = [_transient(0.05, cfl=c)["nu_hot_mean"] for c in (0.5, 0.25, 0.125)]
    order = math.log2(abs(nu[0] - nu[1]) / abs(nu[1] - nu[2]))
    assert 1.8 < order < 2.4, (nu, order)
