"""The cost model: what a run will need before it starts, and the resolution ceiling it sets."""

import math

import pytest

from cavitybench.api.cost import CostModel, check_affordable, estimate
from cavitybench.api.scene import load_scene
from cavitybench.base.errors import InputError
from cavitybench.cli import main
from cavitybench.harness.runner import Case
from cavitybench.plugins import registry


def test_max_resolution_inverts_the_memory_model():
    model = CostModel(60, 0.0045, 2.1, 1.0, 7e-5, 2.2)
    for aspect in (1.0, 2.0, 0.5):
        top = model.max_resolution(20000, aspect)
        assert model.memory_mb(top, aspect) <= 20000 < model.memory_mb(top + 1, aspect)
    assert model.max_resolution(10) == 0  # below the base: nothing fits


def test_every_inhouse_solver_has_a_model():
    """Every solver of the default set declares what its runs cost (external programs may)."""
    for name in registry.default_solvers():
        model = registry.get_solver_class(name).cost_model
        assert model is not None, name
        assert model.fitted_to, f"{name}: a model names the runs it was fitted to"


def test_a_case_above_the_machine_is_refused_and_allow_large_lets_it_through():
    big = Case("fd", load_scene("dvd-1e3"), 100000)
    with pytest.raises(InputError) as err:
        check_affordable([big], memory_mb=24 * 1024)
    text = str(err.value)
    from cavitybench.api.cost import MEMORY_SHARE

    top = registry.get_solver_class("fd").cost_model.max_resolution(MEMORY_SHARE * 24 * 1024)
    assert 1000 < top < 3000  # a sparse 2-D LU: a few million nodes in 24 GB
    assert "fd=100000" in text and f"at most {top} for fd" in text and "--allow-large" in text
    check_affordable([big], allow_large=True, memory_mb=24 * 1024)
    check_affordable([Case("fd", load_scene("dvd-1e3"), 81)], memory_mb=24 * 1024)


def test_the_aspect_ratio_counts():
    """A cavity twice as tall has twice the points at the same resolution."""
    tall = load_scene("dvd-1e3").with_(aspect=2.0)
    square = Case("spectral", load_scene("dvd-1e3"), 64)
    assert estimate(Case("spectral", tall, 64))[0] > estimate(square)[0]
    model = registry.get_solver_class("spectral").cost_model
    assert estimate(Case("spectral", tall, 64))[0] == pytest.approx(
        model.memory_mb(64 * math.sqrt(2.0)))


def test_the_cli_refuses_before_any_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for args in (["run", "dvd-1e3", "--solver", "fd", "--resolution", "100000"],
                 ["compare", "--solvers", "spectral", "--ra", "1e3", "--resolution", "400"],
                 ["refine", "--solver", "fem", "--resolutions", "8,16,5000"]):
        with pytest.raises(SystemExit) as exit_:
            main(args)
        assert exit_.value.code == 2
        assert "--allow-large" in capsys.readouterr().err
    assert not (tmp_path / "results" / "runs").exists() or \
        not any((tmp_path / "results" / "runs").iterdir())


MEASURED = [("fd", 41), ("fd", 81), ("fem", 16), ("fem", 32), ("spectral", 32),
            ("spectral", 48), ("grid-isph", 21)]


def test_the_memory_model_matches_measured_peaks(tmp_path):
    """The peak memory of fresh runs at Ra = 1e5 within a factor 1.5 of the model either way
    (the model is a ceiling, not a budget: refit it when a solver's memory changes)."""
    from cavitybench.harness.execution import run_cases
    from cavitybench.harness.store import ResultStore

    cases = [Case(s, load_scene("dvd-1e5"), n) for s, n in MEASURED]
    # the runs' own peaks: their companions would measure nothing more
    rows = run_cases(cases, ResultStore(tmp_path / "s"), desc="cost", estimate=False)
    for case in cases:
        row = rows[case.key]
        assert row["status"] == "converged"
        ratio = row["peak_memory_mb"] / estimate(case)[0]
        assert 1 / 1.5 <= ratio <= 1.5, (case.solver_name, case.resolution, ratio)
