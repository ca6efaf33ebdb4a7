"""Every run's discretisation error, from its companion run or the solver's own estimator."""

import json
import math

import numpy as np
import pytest

from cavitybench.analysis import literature
from cavitybench.analysis.estimate import (ESTIMATE_VERSION, OFF, ORDER_FLOOR, RESOLVED,
                                           TWO_GRID_SAFETY, UNDER_RESOLVED, combine,
                                           discretisation_errors, growth_rates,
                                           resolution_verdict, two_grid)
from cavitybench.api.fields import TensorGridFields
from cavitybench.api.scene import load_scene
from cavitybench.api.solver import Capabilities, OptionSpec, RunInfo, Solution, Solver, Status
from cavitybench.cli import main
from cavitybench.harness.execution import CaseSpec, run_cases
from cavitybench.harness.runner import Case, run_case
from cavitybench.harness.store import ResultStore
from cavitybench.plugins import registry


def test_two_grid_gci_of_an_exactly_second_order_sequence_is_three_times_its_error():
    """f_h = f* + C h^2: |f_h - f_2h| / (2^2 - 1) is the error of f_h, and Fs = 3 scales it."""
    exact, c, h = 1.0, 0.7, 0.05
    fine, coarse = exact + c * h**2, exact + c * (2 * h) ** 2
    assert two_grid(fine, coarse, 2.0, 2.0) == pytest.approx(TWO_GRID_SAFETY * c * h**2)
    assert TWO_GRID_SAFETY == 3.0


def _ladder(order, h=(0.025, 0.05, 0.1), exact=2.0, c=3.0):
    """Rows of fine, companion and companion's companion: f = exact + c h^order."""
    return [{"h_eff": hh, "resolution": round(1 / hh) + 1, "nu_hot_mean": exact + c * hh**order}
            for hh in h]


@pytest.mark.parametrize("order, used", [(1.0, 1.0), (0.2, ORDER_FLOOR), (3.0, 2.0),
                                         (1.6, 2.0)])
def test_three_runs_that_converge_slower_than_assumed_widen_the_bar_to_their_order(order,
                                                                                   used):
    """fd assumes order 2. Where the run, its companion and theirs show order 1, the bar
    takes order 1 and covers the error, which the bar at the assumed order misses; an order
    below 0.5 is floored there; a faster order, or one within the asymptotic range (1.6 of
    2, inside 30 %), leaves the assumed one."""
    fine, coarse, coarsest = _ladder(order)
    fd = registry.get_solver_class("fd")
    u, kinds, orders = discretisation_errors(fd, fine, coarse, coarsest)
    assert orders["nu_hot_mean"] == pytest.approx(used)
    assert u["nu_hot_mean"] == pytest.approx(two_grid(fine["nu_hot_mean"],
                                                      coarse["nu_hot_mean"], 2.0, used))
    error = fine["nu_hot_mean"] - 2.0
    assumed = discretisation_errors(fd, fine, coarse)[0]["nu_hot_mean"]
    if order == 1.0:
        assert assumed < error <= u["nu_hot_mean"]
        assert "order 1 observed on 11/21/41, below the 2 assumed" in kinds["nu_hot_mean"]
    if order in (3.0, 1.6):
        assert u["nu_hot_mean"] == assumed and "order 2 assumed" in kinds["nu_hot_mean"]


def test_three_runs_that_oscillate_leave_the_assumed_order():
    fine, coarse, coarsest = _ladder(1.0)
    coarsest["nu_hot_mean"] = 1.9  # below the exact value: the differences change sign
    fd = registry.get_solver_class("fd")
    assert discretisation_errors(fd, fine, coarse, coarsest)[2] == {"nu_hot_mean": 2.0}


def test_each_growth_rate_gets_the_two_grid_estimate_of_its_nearest_companion():
    """The companion's eigenvalue nearest each one is its counterpart, whatever its rank
    there: FEM 48^2 and 24^2 at Pr = 0.01, Ra = 1e5 (the pair near 87i leads at 24^2, the
    real mode -2.81 at 48^2)."""
    from cavitybench.plugins.registry import get_solver_class

    def row(h, full):
        return {"h_eff": h, "run_extra": {"eigenvalues": {"leading": full[0], "full": full}}}
    fine = row(1 / 48, [[-2.81, 0.0], [-3.398, 87.07]])
    coarse = row(1 / 24, [[1.107, 86.76], [-2.79, 0.0], [-4.1, 0.0]])
    fem = get_solver_class("fem")
    first, second = growth_rates(fem, fine, coarse)
    assert first["companion"] == [-2.79, 0.0] and second["companion"] == [1.107, 86.76]
    assert first["u"] == pytest.approx(TWO_GRID_SAFETY * 0.02 / (2.0 ** 3 - 1))
    assert second["u"] == pytest.approx(TWO_GRID_SAFETY * 4.505 / (2.0 ** 3 - 1))
    assert growth_rates(fem, fine, {"h_eff": 1 / 24}) is None


def test_own_and_discretisation_uncertainties_add_in_quadrature():
    u, kinds = combine({"nu": 3.0}, {"nu": "noise"}, {"nu": 4.0, "u_max": 1.0},
                       {"nu": "disc", "u_max": "disc"})
    assert u == {"nu": 5.0, "u_max": 1.0}
    assert kinds == {"nu": "noise + disc", "u_max": "disc"}


def test_a_steady_run_carries_an_error_bar_that_covers_the_reference_and_is_sharp():
    """fd at 21^2, Ra = 1e3: every headline value gets its two-grid GCI from the run at 11^2,
    covers the literature value, and is no more than five times the actual error."""
    row, _, _ = run_case(Case("fd", load_scene("dvd-1e3"), 21))
    disc = row["discretisation"]
    assert disc["status"] == "estimated" and disc["companion_resolution"] == 11
    for metric in ("nu_hot_mean", "u_max", "v_max"):
        ref = literature.primary(1e3, metric)
        u = row["uncertainty"][metric]
        error = abs(row[metric] - ref.value)
        assert error <= math.hypot(u, ref.uncertainty), metric
        assert u <= 5 * max(error, ref.uncertainty), metric
        assert "two-grid GCI" in row["uncertainty_kind"][metric]
    assert row["estimate_s"] < row["wall_s"]


def test_a_run_checks_its_order_with_the_companions_companion_and_counts_its_cost(tmp_path):
    """fd at 21: companion 11, order check 7; estimate_s is the two runs' wall time. The
    Lagrangian solver, whose values carry noise, runs no order check."""
    store = ResultStore(tmp_path)
    row, _, _ = run_case(Case("fd", load_scene("dvd-1e4"), 21), store)
    disc = row["discretisation"]
    assert disc["companion_resolution"] == 11 and disc["order_check_resolution"] == 7
    assert disc["order_check_status"] == "converged" and disc["version"] == ESTIMATE_VERSION
    walls = [store.get(disc[k])["wall_s"] for k in ("companion_key", "order_check_key")]
    assert row["estimate_s"] == pytest.approx(sum(walls))
    assert set(disc["orders"]) >= {"nu_hot_mean", "u_max", "v_max"}
    assert not registry.get_solver_class("lagrangian-isph").checks_order


@pytest.mark.parametrize("solver, resolution, check", [
    ("grid-isph", 41, 11), ("fd", 21, 7), ("fem", 16, 4),
    # 21 -> 11 -> 9 (grid ISPH's smallest): a ratio of 1.22, too close to observe an order
    ("grid-isph", 21, None),
    # 9 -> 5, fd's smallest: nothing coarser
    ("fd", 9, None),
    ("lagrangian-isph", 40, None)])
def test_the_order_check_runs_h_x_4_where_that_is_at_least_4_3_coarser_than_the_companion(
        solver, resolution, check):
    from cavitybench.harness.runner import companion_case, order_check_case

    case = Case(solver, load_scene("dvd-1e3"), resolution)
    found = order_check_case(case, companion_case(case))
    if check is None:
        assert found is None
    else:
        assert found.resolution == check


def test_a_row_estimated_by_an_older_estimate_is_estimated_again_when_reused(tmp_path):
    """A stored row whose estimate predates the order check (version 1) gets it on reuse,
    from its stored companions; its own uncertainty is not counted twice."""
    store = ResultStore(tmp_path)
    case = Case("fd", load_scene("dvd-1e4"), 21)
    fresh, _, _ = run_case(case, store)
    old = json.loads(json.dumps(fresh))
    for k in ("version", "order_check_key", "order_check_resolution", "order_check_status",
              "orders"):
        old["discretisation"].pop(k)
    old["uncertainty"] = {m: 2 * u for m, u in old["uncertainty"].items() if u is not None}
    store.write(old)
    again, _, reused = run_case(case, store)
    assert reused and again["discretisation"]["version"] == ESTIMATE_VERSION
    for m in ("nu_hot_mean", "u_max", "v_max", "nu_max"):
        assert again["uncertainty"][m] == pytest.approx(fresh["uncertainty"][m]), m


def test_the_estimate_can_be_turned_off_and_the_row_says_so():
    row, _, _ = run_case(Case("fd", load_scene("dvd-1e3"), 11), estimate=False)
    assert row["discretisation"] == {"status": OFF}
    assert row["uncertainty"].get("nu_hot_mean") is None


def test_a_stored_row_without_an_estimate_gains_it_when_reused(tmp_path):
    store = ResultStore(tmp_path)
    case = Case("fd", load_scene("dvd-1e3"), 13)
    run_case(case, store, estimate=None)  # a row as stores held them before
    assert "discretisation" not in store.get(case.key)
    row, _, reused = run_case(case, store)
    assert reused and row["discretisation"]["status"] == "estimated"
    assert store.get(case.key)["discretisation"]["companion_resolution"] == 7
    assert store.get(row["discretisation"]["companion_key"])["resolution"] == 7


def test_a_study_estimates_its_runs_through_stored_companions(tmp_path):
    """The companions run as cases of their own (stored, reused); a case that is another's
    companion is not run twice."""
    store = ResultStore(tmp_path)
    cases = [Case("fd", load_scene("dvd-1e3"), n) for n in (11, 21)]
    rows = run_cases(cases, store, in_process=True)
    assert rows[cases[1].key]["discretisation"]["companion_key"] == cases[0].key
    assert rows[cases[1].key]["discretisation"]["companion_reused"]
    assert rows[cases[0].key]["discretisation"]["companion_resolution"] == 7  # odd: see fd
    # 21's order check is 11's companion at 7, run once; 11's is at 5
    seven = rows[cases[0].key]["discretisation"]["companion_key"]
    assert rows[cases[1].key]["discretisation"]["order_check_key"] == seven
    assert rows[cases[0].key]["discretisation"]["order_check_resolution"] == 5
    assert len(store.keys()) == 4
    # its cost: the companion's run and the order check's
    walls = sum(store.get(k)["wall_s"] for k in (cases[0].key, seven))
    assert rows[cases[1].key]["estimate_s"] == pytest.approx(walls)
    off = run_cases([Case("fd", load_scene("dvd-1e4"), 11)], store, in_process=True,
                    estimate=False)
    assert [r["discretisation"] for r in off.values()] == [{"status": OFF}]


def test_every_repeat_of_a_case_is_estimated_against_the_first_repeats_companions(tmp_path):
    """Two repeats in a study run one companion and one order check, and a repeat run
    alone is compared with the first repeat's companion too."""
    store = ResultStore(tmp_path)
    scene = load_scene("dvd-1e3")
    cases = [Case("fd", scene, 11, repeat=k) for k in (0, 1)]
    rows = run_cases(cases, store, in_process=True)
    first = Case("fd", scene, 7)
    assert {r["discretisation"]["companion_key"] for r in rows.values()} == {first.key}
    assert len(store.keys()) == 4  # the two repeats, the companion at 7, its check at 5
    alone, _, _ = run_case(Case("fd", scene, 11, repeat=2), ResultStore(tmp_path / "b"))
    assert alone["discretisation"]["companion_key"] == first.key


def test_the_spectral_solver_bounds_its_error_by_its_chebyshev_tail():
    """No companion run: the tail of the solution's own expansion bounds every metric's
    error, and the bound covers the literature (Hortmann et al. 1990 at Ra = 1e4)."""
    row, _, _ = run_case(Case("spectral", load_scene("dvd-1e4"), 24))
    assert "discretisation" not in row  # the solver's own estimate, no companion
    ref = literature.primary(1e4, "nu_hot_mean")
    u = row["uncertainty"]["nu_hot_mean"]
    # degree 24 resolves Nu at Ra = 1e4 to far better than 1e-5 of itself: so must its bound
    assert 0 < u < 1e-5 * row["nu_hot_mean"]
    assert "Chebyshev tail" in row["uncertainty_kind"]["nu_hot_mean"]
    assert abs(row["nu_hot_mean"] - ref.value) <= math.hypot(u, ref.uncertainty)
    values = [m for m in row["uncertainty"] if not m.endswith(("_x", "_y", "_node"))]
    assert values and all(row["uncertainty"][m] > 0 for m in values)


def test_resolution_verdict():
    row = {"nu_hot_mean": 2.0, "u_max": 10.0, "v_max": 10.0,
           "uncertainty": {"nu_hot_mean": 0.01, "u_max": 0.05, "v_max": 0.2}}
    assert resolution_verdict(row) == (UNDER_RESOLVED, "v_max", pytest.approx(0.02))
    row["uncertainty"]["v_max"] = 0.05
    assert resolution_verdict(row)[0] == RESOLVED
    row["uncertainty"]["v_max"] = None
    assert resolution_verdict(row)[0] == "unknown"


def test_run_exits_4_when_under_resolved(tmp_path, capsys, monkeypatch):
    """A coarse run converges (status converged) but its error bar on Nu, u_max or v_max
    exceeds 1 %: the verdict says under-resolved and the exit code is 4."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(["run", "dvd-1e5", "--solver", "fd", "--resolution", "21", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert exit_.value.code == 4
    assert out["status"] == "converged" and out["resolution_verdict"] == UNDER_RESOLVED
    assert out["timing"]["estimate_s"] > 0


def test_a_run_no_coarser_companion_resolves_is_under_resolved(tmp_path, capsys, monkeypatch):
    """fem 24^2 at Ra = 1e8 converges, but neither its 12^2 companion nor the fallback at
    18^2 does: no coarser grid resolves the flow, so the run is at the edge of its own
    (u_max is 17.65 % off Le Quere's 1991 value): under-resolved, exit code 4."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(["run", "lequere-1e8", "--solver", "fem", "--resolution", "24", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert exit_.value.code == 4 and out["status"] == "converged"
    assert out["resolution_verdict"] == UNDER_RESOLVED
    assert out["discretisation"]["companions_tried"] == [12, 18]


class _CoarseFails(Solver):
    """A plugin that converges from 20 cells per side up and diverges below: the shape of FEM
    at Ra = 1e8 above, in milliseconds (the fluid at rest, T = 1 - x)."""

    name = "coarse-fails"
    description = "test plugin: diverges below 20 cells"
    capabilities = Capabilities()
    resolution_meaning = "cells per side"
    default_resolution = 24
    min_resolution = 4
    refinement_ladder = (12, 24, 48)

    def converges(self, resolution, progress):
        return resolution >= 20

    def solve(self, scene, resolution, options, progress):
        if not self.converges(resolution, progress):
            return Solution(self.name, resolution, resolution**2,
                            RunInfo(Status.DIVERGED, "too coarse for this flow"))
        x = np.linspace(0, 1, resolution + 1)
        y = np.linspace(0, scene.aspect, resolution + 1)
        T = 1 - np.meshgrid(x, y, indexing="ij")[0]
        zero = np.zeros_like(T)
        fields = TensorGridFields(x, y, {"u": zero, "v": zero, "T": T, "psi": zero,
                                         "qx": zero})
        return Solution(self.name, resolution, T.size, RunInfo(Status.CONVERGED, "exact"),
                        nu_hot_mean=1.0, nu_cold_mean=1.0, fields=fields)


def test_a_study_tries_the_finer_companion_where_the_first_fails(tmp_path):
    """The same through run_cases: the 12 companion fails, the 18 fallback is run after it as
    a case of its own, and fails too (a plugin of that shape, registered by hand, runs here)."""
    registry.register_solver(_CoarseFails)
    try:
        case = Case(_CoarseFails.name, load_scene("dvd-1e3"), 24)
        rows = run_cases([case], ResultStore(tmp_path), in_process=True)
    finally:
        registry.unregister_solver(_CoarseFails.name)
    disc = rows[case.key]["discretisation"]
    assert disc["companions_tried"] == [12, 18] and disc["status"].startswith("none")
    assert resolution_verdict(rows[case.key])[0] == UNDER_RESOLVED


class _MarginalCoarse(_CoarseFails):
    """A noisy march near its stability limit: 16 to 19 cells diverge in the first
    realisation and converge in the next (Lagrangian ISPH's 30^2 at Ra = 1e6: 1 in 10)."""

    name = "marginal-coarse"
    realisations = True

    def converges(self, resolution, progress):
        return resolution >= 20 or (resolution >= 16 and progress.repeat > 0)


@pytest.mark.parametrize("through", ["study", "run"])
def test_a_diverged_companion_is_tried_on_another_realisation_where_there_are_some(tmp_path,
                                                                                   through):
    """Estimate version 5: where h x 4/3 diverges for a solver with realisations, its next
    realisation is the companion, in a study and in a single run alike; its failed runs are
    counted in the estimate's cost. A solver without realisations stops at h x 4/3 (above)."""
    registry.register_solver(_MarginalCoarse)
    try:
        case = Case(_MarginalCoarse.name, load_scene("dvd-1e3"), 24)
        store = ResultStore(tmp_path)
        if through == "study":
            row = run_cases([case], store, in_process=True)[case.key]
        else:
            row = run_case(case, store)[0]
        second = Case(_MarginalCoarse.name, case.scene, 18, repeat=1)
    finally:
        registry.unregister_solver(_MarginalCoarse.name)
    disc = row["discretisation"]
    assert disc["status"] == "estimated" and disc["companions_tried"] == [12, 18, 18]
    assert disc["companion_key"] == second.key and disc["companion_repeat"] == 1
    assert row["estimate_s"] == pytest.approx(sum(store.get(k)["wall_s"] for k in store.keys()
                                                  if k != case.key))


class _Counted(_CoarseFails):
    """_CoarseFails counting its solves."""

    name = "coarse-fails-counted"
    solves = 0

    def solve(self, scene, resolution, options, progress):
        type(self).solves += 1
        return super().solve(scene, resolution, options, progress)


def test_a_row_whose_companions_failed_under_an_older_estimate_tries_again(tmp_path):
    """A stored row of version 4 whose companions all diverged is estimated again on reuse,
    from its stored companions (nothing runs again), and its bar, the solver's own, is not
    given the note of its failure twice."""
    registry.register_solver(_Counted)
    try:
        store = ResultStore(tmp_path)
        case = Case(_Counted.name, load_scene("dvd-1e3"), 24)
        fresh, _, _ = run_case(case, store)
        old = json.loads(json.dumps(fresh))
        old["discretisation"]["version"] = 4
        for k in ("own", "own_kind"):  # as version 4 stored it
            old["discretisation"].pop(k)
        old["uncertainty_kind"] = {"nu_hot_mean": "noise (" + old["discretisation"]["status"]
                                   + ": no discretisation part)"}
        old["uncertainty"] = {"nu_hot_mean": 0.01}
        store.write(old)
        solves = _Counted.solves
        again, _, reused = run_case(case, store)
    finally:
        registry.unregister_solver(_Counted.name)
    disc = again["discretisation"]
    assert reused and disc["version"] == ESTIMATE_VERSION and disc["status"].startswith("none")
    assert _Counted.solves == solves
    assert disc["own_kind"] == {"nu_hot_mean": "noise"}
    assert again["uncertainty_kind"] == {"nu_hot_mean": f"noise ({disc['status']}: no "
                                                        "discretisation part)"}


class _Started(_CoarseFails):
    """A march whose companions start from the run's fields: each run's u is its resolution,
    and it records the u each run started from (None from its own initial state)."""

    name = "started-companions"
    options = (OptionSpec("span", 1.0, "steady span", minimum=0.1),)
    started: list = []

    @classmethod
    def companion_start(cls, scene):
        return {"span": 0.5}

    def solve(self, scene, resolution, options, progress):
        start = progress.start
        self.started.append((resolution, options["span"],
                             None if start is None else float(start.sample("u", 0.5, 0.5))))
        sol = super().solve(scene, resolution, options, progress)
        sol.fields = TensorGridFields(sol.fields.x, sol.fields.y,
                                      {**{k: sol.fields[k] for k in sol.fields.names},
                                       "u": np.full_like(sol.fields["T"], resolution)})
        return sol


@pytest.mark.parametrize("through", ["study", "run"])
def test_a_companion_starts_from_the_fields_of_the_run_it_estimates(tmp_path, through):
    """Where a solver says so, its companion starts from the run's fields with the solver's
    companion options, in a study (the fields read from the store) and in a single run (the
    fields in hand) alike; the start is part of the companion's key, and of its row."""
    registry.register_solver(_Started)
    _Started.started = []
    try:
        case = Case(_Started.name, load_scene("dvd-1e3"), 32)
        store = ResultStore(tmp_path)
        if through == "study":
            row = run_cases([case], store, in_process=True)[case.key]
        else:
            row = run_case(case, store)[0]
        companion = Case(_Started.name, case.scene, 16, {"span": 0.5}, start=case.key)
        unstarted = Case(_Started.name, case.scene, 16, {"span": 0.5})
        crossed = CaseSpec.of(companion).case()  # what a run child is given
    finally:
        registry.unregister_solver(_Started.name)
    # 16 diverges (too coarse), 24 converges: both started from the 32 run's fields; the
    # order check's 12 starts from the 24 companion's
    assert _Started.started == [(32, 1.0, None), (16, 0.5, 32.0), (24, 0.5, 32.0),
                                (12, 0.5, 24.0)]
    disc = row["discretisation"]
    assert disc["status"] == "estimated" and disc["companions_tried"] == [16, 24]
    assert companion.key != unstarted.key and store.get(companion.key)["start"] == case.key
    assert crossed.key == companion.key and crossed.start == case.key
    assert store.get(disc["companion_key"])["start"] == case.key
    assert row["start"] is None
    assert row["uncertainty_kind"]["nu_hot_mean"].endswith("at 24 started from this one's fields")


def test_a_run_whose_start_is_not_stored_fails_with_the_reason(tmp_path):
    """A started run whose start has no stored fields is an error row that names the start,
    before any work; nothing else breaks."""
    registry.register_solver(_Started)
    _Started.started = []
    try:
        case = Case(_Started.name, load_scene("dvd-1e3"), 24, start="0" * 20)
        row = run_case(case, ResultStore(tmp_path), estimate=None)[0]
    finally:
        registry.unregister_solver(_Started.name)
    assert row["status"] == Status.ERROR and _Started.started == []
    assert row["reason"] == f"no stored fields of the run {'0' * 20} it starts from"


def test_a_run_stored_without_its_fields_gets_companions_from_rest(tmp_path):
    """A row stored before every run kept its fields cannot start a companion: its
    companions start from rest (the solver's own initial state), and its bar is made, not
    lost to a companion that cannot start."""
    registry.register_solver(_Started)
    _Started.started = []
    try:
        case = Case(_Started.name, load_scene("dvd-1e3"), 32)
        row = run_case(case, ResultStore(tmp_path / "with"), estimate=None)[0]
        old = ResultStore(tmp_path / "old")
        old.write({**row, "has_arrays": False})  # the row alone, as an old store holds it
        _Started.started = []
        again, _, reused = run_case(case, old)
    finally:
        registry.unregister_solver(_Started.name)
    assert reused and again["discretisation"]["status"] == "estimated"
    # from rest at 16 (diverges) and 24; the order check's 12 starts from 24's fields
    assert _Started.started == [(16, 1.0, None), (24, 1.0, None), (12, 0.5, 24.0)]
    assert old.get(again["discretisation"]["companion_key"])["start"] is None
