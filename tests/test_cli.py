"""Command line: bad input gives one line, exit code 2, no traceback; outputs are complete."""

import json
import subprocess
import sys

import pytest


def cli(*args, cwd=None):
    code = "import sys; from cavitybench.cli import main; main(sys.argv[1:])"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          cwd=cwd)


@pytest.mark.parametrize("args,needle", [
    (["run", "no-such-preset", "--solver", "fd"], "scene"),
    (["run", "dvd-1e3", "--solver", "nosuch"], "solver"),
    (["run", "dvd-1e3", "--solver", "fd", "--resolution", "3"], "resolution"),
    (["run", "dvd-1e3", "--solver", "fd", "--resolution", "many"], "--resolution"),
    (["run", "dvd-1e3", "--solver", "fd", "--option", "wall_vorticity=magic"], "wall_vorticity"),
    (["run", "dvd-1e3", "--solver", "fd", "--option", "nosuch=1"], "option"),
    (["run", "dvd-1e3", "--solver", "fd", "--option", "newton_tol=abc"], "newton_tol"),
    (["compare", "--ra", "-1e3", "--solvers", "fd"], "ra"),
    (["compare", "--ra", "nan", "--solvers", "fd"], "ra"),
    (["compare", "--ra", "inf", "--solvers", "fd"], "ra"),
    (["compare", "--solvers", "fd", "--resolution", "fem=3"], "--resolution"),
    (["compare", "--solvers", "fd", "--reference", "Nobody2020"], "--reference"),
    (["run", "dvd-1e3"], "--solver"),
])
def test_bad_input_exit_2_no_traceback(args, needle, tmp_path):
    out = cli(*args, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert "Traceback" not in out.stderr
    assert needle in out.stderr


@pytest.mark.parametrize("text,needle", [
    ("ra = -1\n", "ra"), ("pr = 0\n", "pr"), ("ra = 1e3\nfoo = 1\n", "foo"),
    ("ra = 'high'\n", "ra"), ("ra = [\n", "TOML"),
])
def test_bad_scene_files(tmp_path, text, needle):
    p = tmp_path / "s.toml"
    p.write_text(text)
    out = cli("run", str(p), "--solver", "fd", "--resolution", "9", cwd=tmp_path)
    assert out.returncode == 2 and needle in out.stderr and "Traceback" not in out.stderr


def test_run_json_contract(tmp_path):
    out = cli("run", "dvd-1e3", "--solver", "fd", "--resolution", "21", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    for key in ("solver", "resolution", "h_eff", "scene", "status", "metrics", "timing",
                "peak_memory_mb"):
        assert key in data
    for key in ("nu_hot_mean", "nu_cold_mean", "nu_bar", "nu_max", "nu_max_y", "nu_min",
                "nu_min_y", "u_max", "u_max_y", "v_max", "v_max_x", "psi_mid", "psi_max",
                "psi_max_x", "psi_max_y", "u_max_node", "u_max_y_node", "nu_max_node"):
        assert isinstance(data["metrics"][key], float), key
    assert set(data["timing"]) == {"setup_s", "warmup_s", "solve_s"}
    assert data["scene"]["ra"] == 1000.0 and data["status"] == "converged"


def test_solvers_json(tmp_path):
    out = cli("solvers", "--json", cwd=tmp_path)
    fd = next(i for i in json.loads(out.stdout) if i["name"] == "fd")
    for key in ("description", "capabilities", "resolution_meaning", "default_resolution",
                "min_resolution", "available", "reason"):
        assert key in fd


def test_compare_then_report_rerenders_identically(tmp_path):
    out = cli("compare", "--solvers", "fd", "--ra", "1e3,1e4", "--resolution", "fd=17",
              "--out", "rep", "--store", "st", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    md = (tmp_path / "rep" / "compare.md").read_text()
    html = (tmp_path / "rep" / "compare.html").read_text()
    assert "Table 1" in md and "<table>" in html and "Hortmann" in md
    assert "| 1e+04 | Nu hot mean | 2." in md
    # reuse: the second compare runs nothing
    again = cli("compare", "--solvers", "fd", "--ra", "1e3,1e4", "--resolution", "17",
                "--out", "rep2", "--store", "st", cwd=tmp_path)
    assert again.returncode == 0
    rep = cli("report", "--store", "st", "--out", "rep3", cwd=tmp_path)
    assert rep.returncode == 0, rep.stderr
    assert (tmp_path / "rep3" / "compare.md").read_text() == md
    assert len(list((tmp_path / "st" / "runs").glob("*.parquet"))) == 2


def test_refine_writes_three_grid_report(tmp_path):
    out = cli("refine", "--solver", "fd", "--ra", "1e4", "--resolutions", "11,21,41",
              "--out", "rep", "--store", "st", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    md = (tmp_path / "rep" / "refine-fd-ra1e4.md").read_text()
    assert "Three-grid analysis" in md and "| Nu hot mean | 11/21/41 | monotone |" in md


def test_refine_needs_three_resolutions(tmp_path):
    out = cli("refine", "--solver", "fd", "--resolutions", "11,21", cwd=tmp_path)
    assert out.returncode == 2 and "--resolutions" in out.stderr
