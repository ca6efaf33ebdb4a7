"""The stability study: oscillation measurement and maps over every axis."""

import numpy as np
import pytest

from cavitybench.cli import main
from cavitybench.studies.stability import oscillation


def test_oscillation_measures_period_and_amplitude():
    t = np.linspace(0, 2, 2001)
    nu = 30 + 0.2 * np.sin(2 * np.pi * t / 0.05)
    osc = oscillation(t, nu)
    assert osc["period"] == pytest.approx(0.05, rel=1e-3)
    assert osc["amplitude"] == pytest.approx(0.2, rel=5e-3)  # 50 samples per period
    assert osc["mean"] == pytest.approx(30, rel=1e-5)
    assert oscillation(t, 30 + 0.1 * np.exp(-t)) is None  # decaying to steady: no oscillation


def test_stability_over_time_step_and_prandtl(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # the time-step axis is a factor on the solver's time-step option (dt_safety here,
    # default 1: the factors are its values)
    main(["stability", "--solvers", "lagrangian-isph", "--x", "time_step", "--y",
          "resolution", "--ra", "1e4", "--resolutions", "12", "--time-step", "1,30",
          "--hard-timeout", "120"])
    md = (tmp_path / "results" / "reports" / ("stability-time_step-resolution-solvers-"
          "lagrangian-isph-ra-1e4-resolutions-12-time-step-1-30.md")).read_text()
    assert "| 1 | 12 | stable |" in md and "| 30 | 12 | **diverged** |" in md  # marked
    main(["stability", "--solvers", "fd", "--x", "pr", "--y", "ra", "--ra", "1e3,1e5",
          "--pr", "0.01,0.71,1000", "--resolutions", "11"])
    md = (tmp_path / "results" / "reports" /
          "stability-pr-ra-solvers-fd-ra-1e3-1e5-pr-0.01-0.71-1000-resolutions-11.md").read_text()
    # Newton converges in every cell at 11^2 (measured: 13 to 46 iterations); a cell that
    # diverged or timed out would be a regression, not an alternative outcome
    assert md.count("| stable |") == 6


def test_a_steady_state_past_the_onset_is_physically_unstable_not_stable():
    """Numerically converged is not physically stable: past the scene's onset (here the
    literature's, Le Quere & Behnia 1998 for the adiabatic square at Pr = 0.71; Winters 1987
    with conducting walls) a converged steady cell is marked as such."""
    from cavitybench.studies.onset import physical_onset
    from cavitybench.studies.stability import classify

    adiabatic = {"ra": 2e8, "pr": 0.71, "aspect": 1.0, "horizontal_walls": "adiabatic"}
    onset = physical_onset(adiabatic)
    assert onset == (1.82e8, "LeQuereBehnia1998")
    row = {"status": "converged", "ra": 2e8, "mode": "steady", "reason": ""}
    assert classify(row, None, onset)[0] == "physically unstable"
    assert classify(dict(row, ra=1e8), None, onset)[0] == "stable"
    conducting = dict(adiabatic, horizontal_walls="conducting")
    assert physical_onset(conducting)[0] == 2.1e6
    assert physical_onset(dict(adiabatic, pr=2.0)) is None  # no anchor, no stored onset
