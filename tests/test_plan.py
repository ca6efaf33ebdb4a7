"""The plan: error estimates from stored refinements and the cheapest way to a tolerance."""

import pytest

from cavitybench.cli import main
from cavitybench.plan import estimate_errors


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
                if "measured error against the primary reference" in line]
    assert len(measured) == 3 and max(measured) < 1.0


def test_plan_without_data_says_what_to_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    main(["plan", "dvd-1e5", "--tolerance", "0.5%"])
    assert "cavitybench refine --solver fd --ra 100000" in capsys.readouterr().out


def test_plan_refuses_a_steady_model_past_the_onset(tmp_path):
    """Past Le Quere & Behnia's Ra_c = 1.82e8 a steady solve finds the unstable branch: the plan
    refuses it and proposes a transient run whose step resolves the buoyancy frequency."""
    import math

    from cavitybench.plan import explore_and_plan
    from cavitybench.scene import load_scene
    from cavitybench.study import Runner

    scene = load_scene("lequere-1e8").with_(ra=2e8)
    plan = explore_and_plan(scene, 0.01, Runner(str(tmp_path / "s")), explore=False)
    assert plan.chosen is None and plan.mode.startswith("transient")
    assert "refused" in plan.advice and "1.82e+08" in plan.advice
    dt = 2 * math.pi / math.sqrt(2e8 * 0.71) / 40
    assert f"{dt:.3g}" in plan.advice
    below = explore_and_plan(load_scene("lequere-1e8"), 0.01, Runner(str(tmp_path / "s")),
                             explore=False)
    assert "refused" not in below.advice
