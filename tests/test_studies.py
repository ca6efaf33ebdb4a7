"""The studies of the harness on tiny grids: sweep, tradeoff, stability, plan, dashboard, and
re-rendering every report from the store."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from cavitybench import InputError
from cavitybench.cli import main
from cavitybench.plan import estimate_errors
from cavitybench.stability import oscillation
from cavitybench.store import ResultStore
from cavitybench.studies import parse_range
from cavitybench.tradeoff import cost_to_reach, pareto_front


def test_parse_range():
    assert parse_range("1e3:1e8:log") == [1e3, 1e4, 1e5, 1e6, 1e7, 1e8]
    assert parse_range("1e3:1e5:5:log") == pytest.approx([1e3, 3162.28, 1e4, 31622.8, 1e5])
    assert parse_range("0:1:3:lin") == [0.0, 0.5, 1.0]
    assert parse_range("1e3, 2e3") == [1e3, 2e3]
    for bad in ("1e3:1e5", "a:b:log", "0:1e5:log", "1e3:1e5:x:log"):
        with pytest.raises(InputError, match="--ra"):
            parse_range(bad)


def test_pareto_front_and_cost_to_reach():
    pts = [(1.0, 0.1), (2.0, 0.2), (3.0, 0.01), (4.0, 0.01), (0.5, 0.5)]
    assert pareto_front(pts) == [(0.5, 0.5), (1.0, 0.1), (3.0, 0.01)]
    path = [(1.0, 0.1), (10.0, 0.001)]
    cost, how = cost_to_reach(path, 0.01)  # log-log midway: error 0.01 at cost sqrt(10)
    assert how == "interpolated" and cost == pytest.approx(math.sqrt(10))
    assert cost_to_reach(path, 0.5) == (1.0, "coarsest run")
    assert cost_to_reach(path, 1e-4) == (None, "not reached")
    # a lucky coarse run does not count: the target is reached for good only at the end
    lucky = [(1.0, 0.001), (2.0, 0.05), (4.0, 0.005)]
    cost, how = cost_to_reach(lucky, 0.01)
    assert how == "interpolated" and 2.0 < cost < 4.0


def test_oscillation_measures_period_and_amplitude():
    t = np.linspace(0, 2, 2001)
    nu = 30 + 0.2 * np.sin(2 * np.pi * t / 0.05)
    osc = oscillation(t, nu)
    assert osc["period"] == pytest.approx(0.05, rel=1e-3)
    assert osc["amplitude"] == pytest.approx(0.2, rel=5e-3)  # 50 samples per period
    assert osc["mean"] == pytest.approx(30, rel=1e-5)
    assert oscillation(t, 30 + 0.1 * np.exp(-t)) is None  # decaying to steady: no oscillation


def test_error_estimates_from_richardson():
    h = [0.1, 0.05, 0.025]
    rows = [{"resolution": k, "h_eff": hk, "nu_hot_mean": 2 + hk**2, "u_max": 1 + hk**2,
             "v_max": 3 - hk**2} for k, hk in enumerate(h)]
    est = estimate_errors(rows)
    assert est[2]["nu_hot_mean"] == pytest.approx(1.25 * 0.025**2 / 2, rel=1e-6)
    assert est[0]["v_max"] == pytest.approx(1.25 * 0.01 / 3, rel=1e-6)


def test_sweep_tradeoff_stability_reports_and_rerender(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    main(["sweep", "--ra", "1e3:1e5:log", "--solvers", "fd", "--resolution", "11"])
    md = (tmp_path / "reports" / "sweep.md").read_text()
    assert "Nu hot mean against Ra" in md and "sweep-fig1.png" in md
    assert (tmp_path / "reports" / "sweep-fig1.png").read_bytes()[:4] == b"\x89PNG"
    html = (tmp_path / "reports" / "sweep.html").read_text()
    assert "data:image/png;base64," in html
    main(["tradeoff", "--ra", "1e4", "--solvers", "fd", "--resolutions", "fd=11/21/41"])
    md = (tmp_path / "reports" / "tradeoff.md").read_text()
    assert "cost to reach" in md and "cheapest solver" in md
    main(["stability", "--solvers", "fd", "--ra", "0,1e3,1e5", "--resolutions", "5,9",
          "--hard-timeout", "60"])
    md = (tmp_path / "reports" / "stability-ra-resolution.md").read_text()
    assert md.count("| stable |") == 6
    n_rows = len(ResultStore(tmp_path / "results").keys())
    for f in (tmp_path / "reports").iterdir():
        f.unlink()
    main(["report"])  # re-renders every study from the store, running nothing
    assert len(ResultStore(tmp_path / "results").keys()) == n_rows
    for stem in ("sweep", "tradeoff", "stability-ra-resolution"):
        assert (tmp_path / "reports" / f"{stem}.html").exists()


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


def test_dashboard_from_two_benchmark_runs(tmp_path, monkeypatch):
    bench = tmp_path / "test_tiny_bench.py"
    bench.write_text("import numpy as np\n\ndef test_sum(benchmark):\n"
                     "    benchmark.extra_info['nu_err'] = 0.001\n"
                     "    benchmark(lambda: np.sum(np.arange(1000)))\n")
    storage = tmp_path / "bench-history"
    for name in ("first", "second"):
        subprocess.run([sys.executable, "-m", "pytest", str(bench), "-q", "-p", "no:cacheprovider",
                        "--benchmark-enable", "--benchmark-only", "-o", "addopts=",
                        f"--benchmark-storage=file://{storage}", f"--benchmark-save={name}"],
                       check=True, capture_output=True, cwd=tmp_path)
    monkeypatch.chdir(tmp_path)
    main(["dashboard", "--history", str(storage), "--out", "dash"])
    md = (tmp_path / "dash" / "dashboard.md").read_text()
    assert "2 saved runs on 1 machine(s)" in md
    assert md.count("| test_sum |") == 2 and "nu_err 0.001" in md


def test_dashboard_without_history_is_an_input_error(tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["dashboard", "--history", str(tmp_path / "none")])
    assert exc.value.code == 2


def test_transient_study(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    main(["transient", "--ra", "1e4", "--solvers", "fd,grid-isph", "--resolution", "13",
          "--t-end", "0.03", "--snapshots", "0.01,0.03", "--history-interval", "0.002"])
    md = (tmp_path / "reports" / "transient-ra1e4.md").read_text()
    assert "Nu_m(t) on both walls" in md and "t = 0.01: streamlines and isotherms" in md
    assert md.count("| converged |") == 2
    # the time-step check ran: a refined-dt row exists for both solvers
    df = ResultStore(tmp_path / "results").load()
    assert len(df) == 2 * 3  # main, refined dt, one snapshot (t = 0.03 is the main run)


def test_time_to_steady():
    from cavitybench.transient import time_to_steady

    t = np.linspace(0, 1, 1001)
    nu = 2 + np.exp(-t / 0.05)
    ts = time_to_steady(t, nu)
    assert ts == pytest.approx(0.05 * np.log(0.5 / 0.01 * 1), abs=0.01)  # |e^{-t/tau}| < 1 % of 2
    assert time_to_steady(t, 2 + t) is None  # still drifting


def test_export_vtk_round_trip(tmp_path, monkeypatch):
    import meshio

    from cavitybench.compare import scene_for_ra
    from cavitybench.runner import Case, run_case

    store = ResultStore(tmp_path / "results")
    row, _, _ = run_case(Case("fd", scene_for_ra(1e3), 11), store)
    monkeypatch.chdir(tmp_path)
    main(["export", row["key"], "--out", "f.vtu"])
    mesh = meshio.read(tmp_path / "f.vtu")
    assert mesh.points.shape[0] == 41 * 41 and {"psi", "T"} <= set(mesh.point_data)
    assert np.allclose(mesh.point_data["T"].reshape(41, 41),
                       store.arrays(row["key"])["picture_T"])


def test_characteristic_times_of_an_overshooting_history():
    from cavitybench.transient import characteristic_times

    t = np.linspace(0, 1, 2001)
    nu = 2 - np.exp(-t / 0.1) * np.cos(2 * np.pi * t / 0.4)  # peak, then a minimum, decaying
    marks = characteristic_times(t, nu)
    k = np.argmax(nu[: 1000])
    assert marks["peak"] == pytest.approx(t[k], abs=1e-3)
    assert marks["before peak"] == pytest.approx(t[k] / 2, abs=1e-3)
    assert marks["peak"] < marks["minimum after peak"] < marks["end"] == 1.0
    mono = characteristic_times(t, 2 - np.exp(-t / 0.1))
    assert "peak" not in mono and set(mono) == {"before peak", "end"}


def test_transient_auto_snapshots(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    main(["transient", "--ra", "1e4", "--solvers", "fd", "--resolution", "13",
          "--t-end", "0.1", "--history-interval", "0.002"])
    md = (tmp_path / "reports" / "transient-ra1e4.md").read_text()
    for label in ("before peak", "peak", "end"):
        assert f"## {label}: streamlines and isotherms" in md


def test_inhouse_reference_and_profile_errors(tmp_path, monkeypatch):
    """The FEM ladder extrapolated into reference profiles; profile errors shrink with
    refinement and appear in the compare report."""
    monkeypatch.chdir(tmp_path)
    main(["reference", "--ra", "1e4", "--resolutions", "6,8,12"])
    md = (tmp_path / "reports" / "inhouse-ra1e4.md").read_text()
    assert "Richardson-extrapolated from fem at 6/8/12" in md
    main(["compare", "--solvers", "fd", "--ra", "1e4", "--resolution", "21"])
    main(["compare", "--solvers", "fd", "--ra", "1e4", "--resolution", "41"])
    md = (tmp_path / "reports" / "compare.md").read_text()
    assert "Profile errors against the in-house reference" in md
    from cavitybench.inhouse import load_reference, profile_errors

    store = ResultStore(tmp_path / "results")
    df = store.load()
    scene = json.loads(df["scene"].iloc[0])
    ref = load_reference(store.root, scene)
    errs = {int(r.resolution): profile_errors(store.arrays(r.key), ref)
            for r in df[df.solver == "fd"].itertuples()}
    for label in ("u(y) at x = 0.5", "T(x) at y = 0.5", "Nu(y) hot wall"):
        assert errs[41][label][0] < 0.5 * errs[21][label][0]  # L2 error falls with refinement


def test_stability_over_time_step_and_prandtl(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    main(["stability", "--solvers", "lagrangian-isph", "--x", "dt_safety", "--y", "resolution",
          "--ra", "1e4", "--resolutions", "12", "--dt-safety", "1,30", "--hard-timeout", "120"])
    md = (tmp_path / "reports" / "stability-dt_safety-resolution.md").read_text()
    assert "| 1 | 12 | stable |" in md and "| 30 | 12 | diverged |" in md
    main(["stability", "--solvers", "fd", "--x", "pr", "--y", "ra", "--ra", "1e3,1e5",
          "--pr", "0.01,0.71,1000", "--resolutions", "11"])
    md = (tmp_path / "reports" / "stability-pr-ra.md").read_text()
    assert md.count("| stable |") + md.count("| diverged |") == 6
