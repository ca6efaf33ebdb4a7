"""Studies on any scene: compare, sweep, refine and tradeoff take a base scene file
(``--scene``) and the physical fields; sweep varies Pr, the aspect ratio and the walls as
well as Ra; every run off the literature is judged against the scene's in-house reference,
built before the runs."""

import subprocess
import sys

import pytest

from cavitybench.cli import main
from cavitybench.harness.store import ResultStore
from cavitybench.studies.base import load_records


def _reports(tmp_path):
    return tmp_path / "results" / "reports"


def test_sweep_over_pr_and_walls_with_in_house_references(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    main(["sweep", "--ra", "1e4", "--pr", "0.71,2", "--walls", "adiabatic,conducting",
          "--solvers", "fd", "--resolution", "21"])
    stem = next(_reports(tmp_path).glob("sweep-*.md")).stem  # the kind and a digest
    md = (_reports(tmp_path) / f"{stem}.md").read_text()
    # four scenes, each with a reference: the literature's for Pr = 0.71 adiabatic, the
    # spectral in-house reference for the three others
    for label in ("Ra = 1e4 |", "Ra = 1e4, Pr = 2 |", "conducting"):
        assert label in md, label
    assert md.count("in-house spectral") >= 3 * 5  # five metrics, three off-literature scenes
    assert "not run" not in md
    keys = len(ResultStore(tmp_path / "results").keys())
    for f in _reports(tmp_path).iterdir():
        f.unlink()
    main(["report"])
    assert (_reports(tmp_path) / f"{stem}.md").read_text() == md
    assert len(ResultStore(tmp_path / "results").keys()) == keys


def test_scene_file_drives_refine_tradeoff_and_compare(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    scene = tmp_path / "conducting.toml"
    scene.write_text("ra = 1e4\nhorizontal_walls = 'conducting'\n")
    main(["refine", "--solver", "fd", "--scene", str(scene), "--resolutions", "11,21,41"])
    md = (_reports(tmp_path) / "refine-fd-ra1e4-conducting.md").read_text()
    assert "conducting" in md.splitlines()[0] and "in-house spectral" in md
    main(["tradeoff", "--solvers", "fd", "--scene", str(scene), "--resolutions",
          "fd=11/21/41"])
    tradeoff = [p for p in _reports(tmp_path).glob("tradeoff-*.md")]
    assert len(tradeoff) == 1 and "cost to reach" in tradeoff[0].read_text()
    # an option given beside the file overrides it
    main(["compare", "--solvers", "fd", "--scene", str(scene), "--walls", "adiabatic",
          "--resolution", "21"])
    assert (_reports(tmp_path) / "compare.md").exists()  # Ra 1e4 from the file, adiabatic
    records = {r.kind: r for r in load_records(tmp_path / "results")}
    assert records["compare"].params["ras"] == [1e4]
    assert records["refine"].params["scene"]["horizontal_walls"] == "conducting"


def cli(*args, cwd):
    code = "import sys; from cavitybench.cli import main; main(sys.argv[1:])"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          cwd=cwd)


@pytest.mark.parametrize("args,needle", [
    (["sweep", "--walls", "adiabatic,magic", "--solvers", "fd"], "--walls"),
    (["sweep", "--pr", "0,1", "--solvers", "fd"], "--pr"),
    (["sweep", "--aspect", "-1", "--solvers", "fd"], "--aspect"),
    (["refine", "--solver", "fd", "--scene", "transient.toml"], "mode"),
    (["compare", "--solvers", "fd", "--scene", "nosuch.toml"], "scene"),
    (["tradeoff", "--solvers", "fd", "--scene", "binary.toml"], "scene"),
])
def test_bad_scene_arguments_exit_2(tmp_path, args, needle):
    (tmp_path / "transient.toml").write_text("ra = 1e4\nmode = 'transient'\n")
    (tmp_path / "binary.toml").write_bytes(b"\xff\xfe\x00garbage")
    out = cli(*args, cwd=tmp_path)
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    assert needle in out.stderr
    assert not (tmp_path / "results" / "runs").exists() or \
        not any((tmp_path / "results" / "runs").iterdir())
