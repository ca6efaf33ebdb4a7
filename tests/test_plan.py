"""The plan: error estimates from stored refinements and the cheapest way to a tolerance."""

import math

import pytest

from cavitybench.cli import main
from cavitybench.studies.plan import estimate_errors


def test_error_estimates_from_richardson():
    h = [0.1, 0.05, 0.025]
    rows = [{"resolution": k, "h_eff": hk, "nu_hot_mean": 2 + hk**2, "u_max": 1 + hk**2,
             "v_max": 3 - hk**2} for k, hk in enumerate(h)]
    est = estimate_errors(rows)
    assert est[2]["nu_hot_mean"] == pytest.approx(1.25 * 0.025**2 / 2, rel=1e-6)
    assert est[0]["v_max"] == pytest.approx(1.25 * 0.01 / 3, rel=1e-6)


def test_plan_run_dvd_1e4_at_one_percent(tmp_path, monkeypatch, capsys):
    """The issue's test: plan --run for dvd-1e4 at 1 % achieves below 1 % against the primary
    reference."""
    monkeypatch.chdir(tmp_path)
    main(["plan", "dvd-1e4", "--tolerance", "1%", "--explore", "--run"])
    out = capsys.readouterr().out
    assert "chosen:" in out
    worst = [line for line in out.splitlines() if line.startswith("achieved:")]
    assert worst and "achieved: within the tolerance" in worst[0]
    measured = [float(line.split()[-2]) for line in out.splitlines()
                if "measured error against the reference" in line]
    assert len(measured) == 3 and max(measured) < 1.0


def test_plan_without_data_says_what_to_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    main(["plan", "dvd-1e5", "--tolerance", "0.5%"])
    assert "cavitybench refine --solver fd --ra 100000" in capsys.readouterr().out


def test_plan_refuses_a_steady_model_past_the_onset(tmp_path):
    """Past Le Quere & Behnia's Ra_c = 1.82e8 a steady solve finds the unstable branch: the plan
    refuses it and proposes a transient run whose step resolves the buoyancy frequency."""
    import math

    from cavitybench.api.scene import load_scene
    from cavitybench.studies.base import Runner
    from cavitybench.studies.plan import explore_and_plan

    scene = load_scene("lequere-1e8").with_(ra=2e8)
    plan = explore_and_plan(scene, 0.01, Runner(str(tmp_path / "s")), explore=False)
    assert plan.chosen is None and plan.mode.startswith("transient")
    assert "refused" in plan.advice and "1.82e+08" in plan.advice
    dt = 2 * math.pi / math.sqrt(2e8 * 0.71) / 40
    assert f"{dt:.3g}" in plan.advice
    below = explore_and_plan(load_scene("lequere-1e8"), 0.01, Runner(str(tmp_path / "s")),
                             explore=False)
    assert "refused" not in below.advice


def test_predicted_resolution_follows_the_formal_order():
    """Bounds 4x the tolerance at order 2: h halves (10 % margin), the ladder's parity kept."""
    from cavitybench.plugins.registry import get_solver_class
    from cavitybench.studies.plan import predicted_resolution

    fd = get_solver_class("fd")  # ladder 21, 41, 81: odd node counts, order 2
    bounds = {"nu_hot_mean": 0.04, "u_max": 0.01, "v_max": 0.02}
    assert predicted_resolution(fd, 21, bounds, 0.01) == 47  # ceil(1.1 * 2 * 21) = 47
    fem = get_solver_class("fem")  # Nu at its formal order (3 for the P2 flux), even ladder
    n = math.ceil(1.1 * 4 ** (1 / fem.order_of("nu_hot_mean")) * 8)
    assert predicted_resolution(fem, 8, bounds, 0.01) == n + n % 2
    # already within: at least one step finer, never the same run again
    assert predicted_resolution(fd, 21, {"nu_hot_mean": 1e-4}, 0.01) == 23


def test_plan_uses_a_single_run_measured_against_the_reference(tmp_path):
    """What compare stores (one run per solver and scene) is enough: its error against the
    literature bounds the error, with no refinement."""
    from cavitybench.api.scene import load_scene
    from cavitybench.harness.runner import Case, run_case
    from cavitybench.harness.store import ResultStore
    from cavitybench.studies.plan import make_plan

    store = ResultStore(tmp_path / "s")
    scene = load_scene("dvd-1e4")
    # a single run, without its companion (and so without an error bar of its own)
    row, _, _ = run_case(Case("fd", scene, 41), store, estimate=False)
    plan = make_plan(store.records(), scene, 0.01, store.root)
    fd = next(c for c in plan.candidates if c.solver == "fd")
    assert fd.basis == "measured" and fd.resolution == 41
    # the bound is the measured error plus the printed reference's half unit
    from cavitybench.analysis.literature import primary
    ref = primary(1e4, "nu_hot_mean")
    expected = abs(row["nu_hot_mean"] / ref.value - 1) + ref.uncertainty / ref.value
    assert fd.estimates["nu_hot_mean"] == pytest.approx(expected, rel=1e-12)
    assert plan.chosen.solver == "fd"


def test_explore_extends_the_ladder_until_the_tolerance_is_met(tmp_path, monkeypatch, capsys):
    """Stored runs that miss the tolerance: the plan predicts a finer resolution, --explore
    runs it (never the refinement already stored) and --run reports what it achieved."""
    from cavitybench.api.scene import load_scene
    from cavitybench.harness.runner import Case, run_case
    from cavitybench.harness.store import ResultStore

    monkeypatch.chdir(tmp_path)
    store = ResultStore(tmp_path / "results")
    run_case(Case("fd", load_scene("dvd-1e4"), 21), store)
    main(["plan", "dvd-1e4", "--tolerance", "0.3%"])
    out = capsys.readouterr().out
    assert "chosen: fd at resolution" in out and "predicted" in out
    main(["plan", "dvd-1e4", "--tolerance", "0.3%", "--explore", "--run"])
    out = capsys.readouterr().out
    assert "exploring: fd at" in out and "exploring: fd at 21" not in out
    assert "achieved: within the tolerance" in out
    assert "(measured" in [line for line in out.splitlines() if line.startswith("chosen:")][0]


def test_plan_answers_an_unknown_stability_with_the_leading_eigenvalues(tmp_path,
                                                                        monkeypatch):
    """Issue 30: no onset is known at Pr = 2, so the stability of a steady state is a
    question. Without --explore the plan says how to answer it (eigenvalues, or a transient
    check); --explore computes them (FEM, here at 8^2 against its companion at 4^2 to keep
    the test short), and the verdict is then stored evidence."""
    from cavitybench.api.scene import Scene
    from cavitybench.plugins.registry import get_solver_class
    from cavitybench.studies import plan as planning
    from cavitybench.studies.base import Runner

    monkeypatch.setattr(get_solver_class("fem"), "default_resolution", 8)
    scene = Scene(ra=1e4, pr=2.0, name="pr2")
    runner = Runner(str(tmp_path / "s"))
    plan = planning.explore_and_plan(scene, 0.05, runner, explore=False)
    assert plan.stability[0] == "unknown"
    assert "`--explore` computes the leading eigenvalues (fem" in plan.advice
    assert "mode = 'transient'" in plan.advice
    verdict, evidence, _ = planning.explore_stability(scene, runner, echo=lambda s: None)
    assert verdict == "stable" and evidence.startswith("fem 8: all ")
    assert "decay beyond their uncertainty" in evidence
    again = planning.explore_and_plan(scene, 0.05, runner, explore=False)
    assert again.stability == (verdict, evidence)
    assert "stability unknown" not in again.advice
    # a growing eigenvalue refuses the steady solve, with a step from its frequency
    monkeypatch.setattr(planning, "stored_stability",
                        lambda *a: ("physically unstable", "fem 48: an eigenvalue grows", 87.0))
    refused = planning.explore_and_plan(scene, 0.05, runner, explore=False)
    assert refused.chosen is None and "refused" in refused.advice
    assert f"{2 * math.pi / 87.0 / 40:.3g}" in refused.advice


def test_a_transient_scene_that_asks_for_its_history_is_planned(tmp_path):
    """The plan's steady exploring runs drop what only a march gives (it used to fail on
    the scene's own outputs)."""
    from cavitybench.api.scene import Scene
    from cavitybench.studies.base import Runner
    from cavitybench.studies.plan import explore_and_plan

    scene = Scene(ra=1e4, mode="transient", t_end=0.1, outputs=("metrics", "history"))
    plan = explore_and_plan(scene, 0.01, Runner(str(tmp_path)), explore=False)
    assert plan.mode == "transient" and plan.chosen is None
