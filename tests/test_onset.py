"""cavitybench.studies.onset: the crossing from stored rows, and which stored onset judges the others.

The eigenvalue searches themselves run in tests/test_spectral_stability.py; here the rows are
written by hand (a growth rate linear in log Ra through a chosen zero), so that the choice of
the reference onset is tested on its own."""

import hashlib
import math

import pytest

from cavitybench.harness.store import ResultStore
from cavitybench.studies.base import StudyRecord
from cavitybench.studies.onset import OnsetStudy, crossing, physical_onset, stored_onsets

ADIABATIC = {"pr": 0.71, "aspect": 1.0, "horizontal_walls": "adiabatic"}


def _rows(solver, n, ra_c, omega_c, width=1e-3):
    """Two converged rows of resolution ``n`` bracketing ``ra_c`` (relative ``width``), with
    the pair's growth rate 1e3 ln(Ra / ra_c) and its frequency omega_c at the zero."""
    rows = []
    for ra in (ra_c / (1 + width / 2), ra_c * (1 + width / 2)):
        g = 1e3 * math.log(ra / ra_c)
        key = hashlib.sha256(f"{solver}-{n}-{ra:.9g}".encode()).hexdigest()[:20]
        rows.append({"key": key, "solver": solver, "resolution": n, "options": {},
                     "ra": ra, "status": "converged", "scene": dict(ADIABATIC, ra=ra),
                     "run_extra": {"eigenvalues": {"leading_pair": [g, omega_c + g / 10]}}})
    return rows


def _study(store, solver, stem, per_resolution):
    """An onset study record over hand-written rows: {n: (ra_c, omega_c)}."""
    keys = []
    for n, (ra_c, omega_c) in per_resolution.items():
        for row in _rows(solver, n, ra_c, omega_c):
            store.write(row)
            keys.append(row["key"])
    record = StudyRecord("onset", stem, dict(ADIABATIC, solver=solver,
                                             resolutions=list(per_resolution)), keys)
    record.save(store.root)
    return record


def test_crossing_is_the_zero_of_the_growth_rate_in_log_ra():
    c = crossing(_rows("spectral", 80, 1.8e8, 3950.0))
    assert abs(c["ra_c"] / 1.8e8 - 1) < 1e-12 and abs(c["omega_c"] - 3950.0) < 1e-9
    assert crossing(_rows("spectral", 80, 1.8e8, 3950.0)[:1]) is None  # no bracket


def test_the_most_accurate_stored_onset_judges_the_others(tmp_path):
    """A store with a FEM search (80/96: Ra_c moves by 1.4 %) and the spectral one (80/96:
    0.05 %) of the same scene: the stability map's onset is the spectral one, whatever the
    file names' order ('onset-fem...' sorts first), and the FEM report states its difference
    from it and whether the two uncertainties cover it; the spectral report names no
    in-house reference (nothing stored knows the onset better)."""
    store = ResultStore(tmp_path)
    fem = _study(store, "fem", "onset-fem-adiabatic", {80: (1.787e8, 3884.0),
                                                       96: (1.811e8, 3930.6)})
    spectral = _study(store, "spectral", "onset-spectral-adiabatic",
                      {80: (1.8240e8, 3955.5), 96: (1.8231e8, 3954.9)})
    assert [r.stem for r, _ in stored_onsets(store, 0.71, 1.0, "adiabatic")] == [
        "onset-spectral-adiabatic", "onset-fem-adiabatic"]
    ra_c, source = physical_onset(dict(ADIABATIC, ra=2e8), store)
    assert source == "cavitybench onset (onset-spectral-adiabatic)"
    assert abs(ra_c / 1.8231e8 - 1) < 1e-9
    assert physical_onset(dict(ADIABATIC, horizontal_walls="conducting"), store)[1] == \
        "Winters1987"  # another scene: the stored ones do not apply

    fem_intro = " ".join(OnsetStudy.render(fem, store).intro)
    d = 100 * (1.811e8 / 1.8231e8 - 1)
    assert ("In-house reference: spectral onset (onset-spectral-adiabatic) Ra_c = 1.8231e+08"
            in fem_intro) and f"ours differs by {d:+.2f} % in Ra_c" in fem_intro
    # |1.811e8 - 1.8231e8| = 1.21e6 against hypot(2.4e6, 9e4): covered
    assert "cover the difference." in fem_intro and "do not cover" not in fem_intro
    assert "In-house reference" not in " ".join(OnsetStudy.render(spectral, store).intro)


def test_an_onset_its_uncertainty_does_not_cover_is_said_so(tmp_path):
    store = ResultStore(tmp_path)
    fem = _study(store, "fem", "onset-fem-adiabatic", {80: (1.700e8, 3800.0),
                                                       96: (1.701e8, 3801.0)})
    _study(store, "spectral", "onset-spectral-adiabatic",
           {80: (1.8232e8, 3955.0), 96: (1.8231e8, 3954.9)})
    intro = " ".join(OnsetStudy.render(fem, store).intro)
    assert "do not cover the difference." in intro


def test_an_onset_search_says_its_cost_and_progress_and_resumes_where_it_stopped(
        tmp_path, monkeypatch, capsys):
    """Issue 32, item 7: the search says up front how many runs and seconds it expects, one
    line per run with the bracket's width, and a search stopped after two runs resumes: its
    two runs are reused, and it ends on a crossing within 1 % of Winters's. (The slow tier's
    test_onset_with_conducting_walls_is_winters does it at degrees 24 and 32.)"""
    from cavitybench.studies.base import Runner, run_study
    from cavitybench.studies.onset import OnsetStudy

    def study():
        return OnsetStudy("spectral", [20], horizontal_walls="conducting", ra_start=2.1e6,
                          factor=1.01, rtol=5e-3)
    runner = Runner(str(tmp_path / "store"), estimate=False)
    calls = {"n": 0}
    real = Runner.__call__

    def stop_after_two(self, *a, **k):
        calls["n"] += 1
        if calls["n"] > 2:
            raise KeyboardInterrupt
        return real(self, *a, **k)
    monkeypatch.setattr(Runner, "__call__", stop_after_two)
    capsys.readouterr()
    with pytest.raises(KeyboardInterrupt):
        run_study(study(), runner)
    first = capsys.readouterr().err
    assert "onset: expects about" in first and "s each" in first
    assert first.count("onset 20 [run ") == 2
    monkeypatch.setattr(Runner, "__call__", real)
    record, _ = run_study(study(), runner)
    again = capsys.readouterr().err
    lines = [ln for ln in again.splitlines() if ln.startswith("onset 20 [run ")]
    assert [("(reused)" in ln) for ln in lines[:3]] == [True, True, False], again
    assert "width" in lines[-1] and "runs, 2 reused" in again
    assert "1 run, 0 reused" not in again  # the study's lines, not one summary per run
    res = OnsetStudy.result(record, runner.result_store())
    assert res["per_resolution"][20]["width"] <= 5e-3
    # Winters (1987), Ra_c = 2.1e6 (two digits, CHECKED): degree 20 is within 1 % of it
    assert abs(res["ra_c"] / 2.1e6 - 1) < 0.01, res["ra_c"]
