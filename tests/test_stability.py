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
    # a name too long to read is the kind and a digest (issue 32)
    md = next((tmp_path / "results" / "reports").glob("stability-time_step-resolution-*.md")
              ).read_text()
    # 12^2 converges, with an error bar from its 6^2 companion far above 1 %
    assert "| 1 | 12 | under-resolved |" in md and "| 30 | 12 | **diverged** |" in md
    main(["stability", "--solvers", "fd", "--x", "pr", "--y", "ra", "--ra", "1e3,1e5",
          "--pr", "0.01,0.71,1000", "--resolutions", "11"])
    md = next((tmp_path / "results" / "reports").glob("stability-pr-ra-*.md")).read_text()
    # Newton converges in every cell at 11^2 (measured: 13 to 46 iterations); a cell that
    # diverged or timed out would be a regression, not an alternative outcome
    # converged in every cell, and under-resolved at 11^2 (error bars from 7^2); stability
    # known below the literature's onset at Pr = 0.71 only
    assert md.count("| under-resolved |") == 6
    assert md.count("stability: unknown, no eigenvalues") == 4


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


def _steady(ra, leading=None, u=None, companion=None):
    row = {"status": "converged", "ra": ra, "mode": "steady", "reason": ""}
    if leading is not None:
        row["run_extra"] = {"eigenvalues": {"leading": leading}}
    if u is not None:
        row["discretisation"] = {"growth_rates": [{"eigenvalue": leading, "u": u,
                                                   "companion": companion or leading}]}
    return row


def test_no_state_is_stable_without_evidence():
    """Issue 30: the run's own eigenvalues decide where they were computed and their growth
    rate is beyond its uncertainty, a known onset where it is known, and otherwise the
    verdict is unknown, never stable."""
    from cavitybench.analysis.stability import STABLE, UNKNOWN, UNSTABLE, physical_verdict

    # Pr = 0.01, Ra = 1e5: FEM 48^2 against 24^2, -3.398 ± 3 (4.505 / 7) = ± 1.93
    verdict, evidence = physical_verdict(_steady(1e5, [-3.398, 87.07], 1.93, [1.107, 86.76]),
                                         None)
    assert verdict == STABLE and "-3.398 ± 87.07i (Re lambda ± 1.9" in evidence
    # one eigenvalue of several undecided leaves the whole undecided
    row = _steady(1e5, [-2.81, 0.0], 0.03)
    row["discretisation"]["growth_rates"].append(
        {"eigenvalue": [-3.398, 87.07], "u": 4.0, "companion": [1.107, 86.76]})
    verdict, evidence = physical_verdict(row, None)
    assert verdict == UNKNOWN and "-3.398 ± 87.07i" in evidence
    assert physical_verdict(_steady(1e5, [1.107, 86.76], 0.5), None)[0] == UNSTABLE
    # FEM 24^2 against 12^2: the pair's growth is not resolved, so nothing is decided
    assert physical_verdict(_steady(1e5, [1.107, 86.76], 4.0), None)[0] == UNKNOWN
    assert physical_verdict(_steady(1e5, [-1.107, 86.76], 4.0), None)[0] == UNKNOWN
    # eigenvalues without an uncertainty (estimate off) decide nothing either
    verdict, evidence = physical_verdict(_steady(1e5, [1.107, 86.76]), None)
    assert verdict == UNKNOWN and "no uncertainty" in evidence
    assert physical_verdict(_steady(1e5, [-23.35, 0.0], 0.1), None)[0] == STABLE
    assert physical_verdict(_steady(1e5), None)[0] == UNKNOWN
    # a growth rate at the search's round-off decides nothing either way
    assert physical_verdict(_steady(1e5, [1e-9, 86.76], 0.0), None)[0] == UNKNOWN
    onset = (1.82e8, "LeQuereBehnia1998")
    assert physical_verdict(_steady(2e8), onset)[0] == UNSTABLE
    assert physical_verdict(_steady(1e8), onset)[0] == STABLE
    # its own eigenvalues outrank the onset when they grow below it
    assert physical_verdict(_steady(1e8, [5.0, 100.0], 1.0), onset)[0] == UNSTABLE
    # an undecided growth rate leaves the onset to decide
    assert physical_verdict(_steady(1e8, [5.0, 100.0]), onset)[0] == STABLE
    assert physical_verdict({"status": "diverged", "ra": 1e5}, onset) is None


def test_compare_shows_each_runs_resolution_and_stability_verdicts():
    """Issue 30: the comparison's runs table and console summary carry both verdicts."""
    from cavitybench.studies.compare import verdict_cells

    row = dict(_steady(2e8), pr=0.71, scene={"ra": 2e8, "pr": 0.71, "aspect": 1.0,
                                              "horizontal_walls": "adiabatic"},
               nu_hot_mean=30.0, u_max=300.0, v_max=2000.0,
               uncertainty={"nu_hot_mean": 0.6, "u_max": 1.0, "v_max": 1.0})
    resolved, stability = verdict_cells(row, None)
    assert resolved == "under-resolved (nu_hot_mean ± 2 %)"
    assert stability.startswith("physically unstable: past the onset")
    cold = dict(row, ra=1e5, scene=dict(row["scene"], pr=2.0), uncertainty={})
    assert verdict_cells(cold, None) == ("unknown", "unknown: no eigenvalues computed and no "
                                         "known onset for this Pr, aspect ratio and walls")
    assert verdict_cells({"status": "diverged", "ra": 1e5, "scene": row["scene"]},
                         None) == ("", "")
